"""The speed table of docs/guides/python.md from one sitting's measurements: criterion's medians of
`cargo bench --bench env_step -- 'highway_step_rgb_events_depth_(64|128)px_ClearNoon$'` and the
JSON files `steps_per_second.py --json` wrote (mmrl_highway's venv, highway-env's venv).

    python python/benchmarks/table.py target/criterion mmrl.json highway-env.json
"""

import json
import pathlib
import sys


def main():
    criterion, *files = sys.argv[1:]
    rows = []
    for side in (64, 128):
        est = pathlib.Path(criterion) / f"highway_step_rgb_events_depth_{side}px_ClearNoon" / "new" / "estimates.json"
        median_ns = json.loads(est.read_text())["median"]["point_estimate"]
        rows.append(("Rust `env_step` bench (criterion median), rgb+events+depth", side, 1e9 / median_ns))
    for f in files:
        for r in json.loads(pathlib.Path(f).read_text())["rows"]:
            rows.append((r["env"], r["size"], r["steps_per_second"]))
    rust = {side: sps for name, side, sps in rows if name.startswith("Rust")}
    print("| env (one sitting) | px | steps/s | / Rust |")
    print("|---|---|---|---|")
    for side in (64, 128):
        for name, s, sps in rows:
            if s == side:
                print(f"| {name} | {s} | {sps:.0f} | {sps / rust[side]:.2f} |")


if __name__ == "__main__":
    main()
