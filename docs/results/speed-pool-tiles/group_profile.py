import sys,re
groups=[("direct conv forward kernel",r"direct::avx512::forward_item|direct::avx2::forward"),
("direct conv weight gradient",r"weight_gradient_item|weight_block"),
("direct conv transposes, panels, padding",r"direct::(transpose|backward_input|channel_panels|forward_transposed|backward_params|patch_offsets)"),
("gemm micro-kernels + packing (burn's matmuls)",r"gemm"),
("memmove + memset",r"__mem(move|set|cpy)"),
("burn flex element-wise ops",r"burn_flex::ops::(binary|unary)|macerator|zip_apply|FnMut<A> for &F|Fn<A> for &F|burn_flex::ops"),
("malloc / free",r"malloc|_int_free|cfree|unlink_chunk|free@|_int_realloc|realloc"),
("kernel (page faults, scheduling, locks)",r"\[k\]"),
("agent construction inside the window (not an update)",r"init::orthogonal|InitRng|TensorData::random|ElementRandom|chacha|RngExt::sample|refill_wide|rand_distr"),
]
def load(f):
    tot={g:0.0 for g,_ in groups}; tot["everything else"]=0.0
    for line in open(f):
        m=re.match(r"\s*([\d.]+)%\s+(.*)",line)
        if not m: continue
        p=float(m.group(1)); s=m.group(2)
        for g,rx in groups:
            if re.search(rx,s): tot[g]+=p; break
        else: tot["everything else"]+=p
    return tot
fs=sys.argv[1:]
ts=[load(f) for f in fs]
for g in ts[0]:
    print("| "+g+" | "+" | ".join("%.1f %%"%t[g] for t in ts)+" |")
