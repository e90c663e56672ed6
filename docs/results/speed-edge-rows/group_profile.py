"""Groups a flat `perf report --no-children --sort symbol --stdio` listing by owner (32 px, SAC-AE).

Usage: python3 group_profile.py BEFORE.txt AFTER.txt  -> markdown rows, one column per file.
"""
import re
import sys

GROUPS = [
    ("direct conv forward kernel (forward passes and stride-1 input gradients)", r"direct::avx2::forward"),
    ("direct conv weight gradient kernel", r"weight_gradient_item|weight_block"),
    ("direct conv per-item closures (gradient transposes, bias sums)", r"FnMut<A> for &F>::call_mut"),
    ("direct conv transposes, panels, padding", r"direct::(transpose|channel_panels|backward_input|EdgeRows)"),
    ("gemm micro-kernels + packing (burn's matmuls)", r"gemm"),
    ("memmove + memset", r"__mem(move|set|cpy)"),
    ("burn flex element-wise ops", r"burn_flex::ops|macerator|zip_apply"),
    ("malloc / free", r"malloc|_int_free|cfree|unlink_chunk|free@|realloc"),
    ("kernel (page faults, scheduling, locks)", r"\[k\]"),
    ("agent construction inside the window (not an update)", r"init::orthogonal|InitRng|TensorData::random|ElementRandom|chacha|RngExt::sample|refill_wide"),
]


def load(path):
    totals = {g: 0.0 for g, _ in GROUPS}
    totals["everything else"] = 0.0
    for line in open(path):
        m = re.match(r"\s*([\d.]+)%\s+(.*)", line)
        if not m:
            continue
        share, symbol = float(m.group(1)), m.group(2)
        for group, pattern in GROUPS:
            if re.search(pattern, symbol):
                totals[group] += share
                break
        else:
            totals["everything else"] += share
    return totals


if __name__ == "__main__":
    tables = [load(f) for f in sys.argv[1:]]
    for group in tables[0]:
        print("| " + group + " | " + " | ".join("%.1f %%" % t[group] for t in tables) + " |")
