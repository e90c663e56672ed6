"""Groups a flat `perf report --no-children --sort symbol --stdio` listing by owner (64 px, conv4).

Usage: python3 group_profile.py BEFORE.txt AFTER.txt  -> markdown rows, one column per file.
"""
import re
import sys

GROUPS = [
    ("gemm micro-kernels (conv im2col route and burn's matmuls)", r"gemm_f32::microkernel"),
    ("gemm packing", r"gemm"),
    # channel_patches (ac059a0) and the stride-2 split (the session of 2026-12-24, fourth sitting
    # on) are im2col's copies under their own names.
    ("im2col (patch matrices)", r"kernels::im2col|on_avx2::im2col|channel_patches|split_two_phases|split_phases"),
    ("col2im and the route's closures (input gradients, bias fill)", r"kernels::col2im|on_avx2::col2im|merge_two_phases|merge_phases|Fn<A> for &F>::call$|Fn<A> for &F>::call "),
    ("direct conv forward kernel", r"direct::avx2::forward"),
    ("direct conv weight gradient", r"weight_gradient_item|weight_block"),
    ("memmove + memset", r"__mem(move|set|cpy)"),
    ("burn flex element-wise ops", r"burn_flex::ops|macerator|zip_apply|FnMut<A> for &F"),
    ("malloc / free", r"malloc|_int_free|cfree|unlink_chunk|free@|realloc"),
    ("kernel (page faults, scheduling, locks)", r"\[k\]"),
    ("agent construction inside the window (not an update)", r"init::orthogonal|InitRng|TensorData::random|ElementRandom|chacha|RngExt::sample|refill_wide"),
]


def grouped(samples):
    """Sums (share, symbol) pairs by owner: the first group whose pattern the symbol matches."""
    totals = {g: 0.0 for g, _ in GROUPS}
    totals["everything else"] = 0.0
    for share, symbol in samples:
        for group, pattern in GROUPS:
            if re.search(pattern, symbol):
                totals[group] += share
                break
        else:
            totals["everything else"] += share
    return totals


def load(path):
    samples = []
    for line in open(path):
        m = re.match(r"\s*([\d.]+)%\s+(.*)", line)
        if m:
            samples.append((float(m.group(1)), m.group(2)))
    return grouped(samples)


if __name__ == "__main__":
    tables = [load(f) for f in sys.argv[1:]]
    for group in tables[0]:
        print("| " + group + " | " + " | ".join("%.1f %%" % t[group] for t in tables) + " |")
