"""docs/results/speed-edge-rows/group_profile.py's grouping with one more row: Adam's own frame.

Usage: python3 group_profile.py BEFORE.txt AFTER.txt ...  -> markdown rows, one column per file.
"""
import importlib.util
import pathlib
import sys

spec = importlib.util.spec_from_file_location(
    "edge_rows_groups", pathlib.Path(__file__).parent.parent / "speed-edge-rows" / "group_profile.py")
base = importlib.util.module_from_spec(spec)
spec.loader.exec_module(base)
at = [g for g, _ in base.GROUPS].index("gemm micro-kernels + packing (burn's matmuls)") + 1
base.GROUPS.insert(at, ("Adam's own frame (`step_dyn`: burn's Adam before, the fused loop after)",
                        r"DynOptimizer>::step_dyn|fused_adam"))

tables = [base.load(f) for f in sys.argv[1:]]
for group in tables[0]:
    print("| " + group + " | " + " | ".join("%.1f %%" % t[group] for t in tables) + " |")
