#!/usr/bin/env python3
"""The README's Results table, printed from the published studies' comparisons.csv (numbers are
copied from `mmrl report`'s output, never typed).

    python3 scripts/claims-table.py [final|auc] [screen|decide|decide-avx2|sequential]

`screen` (the default): the 3-seed studies of every claim; `decide`: the one-instruction-set
studies that add seeds until a pair is decided (examples/mini/decide*.toml, AVX-512);
`decide-avx2`: the same studies re-run on the AVX2 CPU (docs/results/mini-decide-avx2/,
docs/results/mini-decide-refusion-avx2/);
`sequential`: both decisive studies in one table, each pair's verdict the group-sequential
rule's (from the study's per-run/sequential.json: decided at which look, or open after the last
one, against that look's level) rather than the report's fixed-sample one.

Each claim names its study, the two arms and the condition; a row whose arms the report
compares the other way round is flipped (difference negated, interval swapped, P(X > Y) -> 1 - P).
"""
import csv
import json
import sys

# (claim, study, X, Y): the report's pairs, claim side first.
CLAIMS = [
    ("HAVE vs GVE", "mini-main", "HAVE", "GVE"),
    ("HAVE vs LVE", "mini-main", "HAVE", "LVE"),
    ("HAVE vs Transfuser-like", "mini-main", "HAVE", "Transfuser"),
    ("HAVE vs EFNet-like", "mini-main", "HAVE", "EFNet"),
    ("H vs the direct mean (Table A1)", "mini-refusion", "HAVE", "direct-mean"),
    ("bi-level vs uni-level (Fig. A8)", "mini-uni-level", "HAVE", "uni-level"),
    ("HAVE `paper` vs `fused` update", "mini-schedule", "HAVE-paper", "HAVE-fused"),
    ("HAVE vs no reward loss (A.5)", "mini-aux-ablation", "HAVE", "no-reward"),
    ("HAVE vs no aux losses (A.5)", "mini-aux-ablation", "HAVE", "no-aux"),
]

# The decisive studies (one instruction set, seeds added under the group-sequential rule).
DECIDE = [
    ("HAVE vs GVE", "mini-decide", "HAVE", "GVE"),
    ("HAVE vs LVE", "mini-decide", "HAVE", "LVE"),
    ("H vs the direct mean (Table A1)", "mini-decide-refusion", "HAVE", "direct-mean"),
]

# The decisive studies again, on the AVX2 CPU (their own cells: never mixed with the AVX-512 ones).
DECIDE_AVX2 = [
    ("HAVE vs GVE", "mini-decide-avx2", "HAVE", "GVE"),
    ("HAVE vs LVE", "mini-decide-avx2", "HAVE", "LVE"),
    ("H vs the direct mean (Table A1)", "mini-decide-refusion-avx2", "HAVE", "direct-mean"),
]

FLIP = {"ahead": "behind", "behind": "ahead"}


def flipped_verdict(v):
    for a, b in FLIP.items():
        if v.startswith(a) or v.startswith("leaning " + a):
            return v.replace(a, b, 1)
    return v


# The decisive studies by instruction set, for `sequential` (the AVX2 ones complete, first).
SEQUENTIAL = [
    ("AVX2", DECIDE_AVX2),
    ("AVX-512", DECIDE),
]


def sequential_state(study, condition, x, y):
    """The group-sequential rule's word on a pair: (state, level), or None without a record."""
    path = f"docs/results/{study}/per-run/sequential.json"
    try:
        record = json.load(open(path))
    except FileNotFoundError:
        return None
    last = None
    for k, look in enumerate(record["looks"]):
        for pair in look:
            if pair["condition"] == condition and {pair["x"], pair["y"]} == {x, y}:
                last = (k, pair)
    if last is None:
        return None
    k, pair = last
    n = f"{pair['n'][0]} v {pair['n'][1]}"
    if pair["decided"]:
        word = pair["decided"] if pair["x"] == x else FLIP[pair["decided"]]
        return f"{word}: decided at look {k + 1} ({n}, p {pair['p']:.4f} < {pair['level']:.4f})"
    if k + 1 == len(record["stages"]):
        # The last look: the study stops here (`--max-seeds`), whatever it says.
        return f"not told apart at the last look, {k + 1} ({n}, p {pair['p']:.4f} >= {pair['level']:.4f})"
    return f"open after look {k + 1} ({n}, p {pair['p']:.4f} >= {pair['level']:.4f})"


def comparison_rows(measure, study, x, y):
    """The report's rows for the pair X vs Y, claim side first."""
    path = f"docs/results/{study}/comparisons.csv"
    try:
        rows = [r for r in csv.DictReader(open(path)) if r["measure"] == measure]
    except FileNotFoundError:
        return  # not published yet
    for r in rows:
        if {r["x"], r["y"]} != {x, y}:
            continue
        d, lo, hi = float(r["difference"]), float(r["ci_low"]), float(r["ci_high"])
        poi, verdict, nx, ny = float(r["p_improvement"]), r["verdict"], r["n_x"], r["n_y"]
        if r["x"] != x:
            d, lo, hi, poi, verdict, nx, ny = -d, -hi, -lo, 1 - poi, flipped_verdict(verdict), ny, nx
            verdict = verdict.replace(f"n = {ny} vs {nx}", f"n = {nx} vs {ny}")
        yield r, d, lo, hi, poi, verdict, nx, ny


def seeds_needed(r):
    """Seeds per arm for 80 % power, with the core-hours they add."""
    seeds = r["seeds_80_power"] or "> 10000"
    if r["extra_core_hours"]:
        seeds += f" (+{float(r['extra_core_hours']):.1f})"
    return seeds


def main_sequential(measure):
    print(f"| claim | condition | CPU | X - Y, {measure} [95 % CI] | P(X > Y) | n | verdict (sequential rule; fixed-sample for a study without looks) | seeds per arm for 80 % power (more core-h) |")
    print("|---|---|---|---|---|---|---|---|")
    for cpu, claims in SEQUENTIAL:
        for claim, study, x, y in claims:
            for r, d, lo, hi, poi, verdict, nx, ny in comparison_rows(measure, study, x, y):
                state = sequential_state(study, r["condition"], x, y)
                if state is None:
                    state = f"{verdict} (fixed-sample, {nx} v {ny}, p {float(r['welch_p']):.3f})"
                seeds = seeds_needed(r)
                if not r["extra_core_hours"] and verdict in ("ahead", "behind"):
                    # The report prices no more seeds where its fixed-sample rule decided.
                    seeds += " (fixed-sample rule: decided)"
                print(f"| {claim} | {r['condition']} | {cpu} | {d:+.1f} [{lo:+.1f}, {hi:+.1f}] | {poi:.2f} | {nx} v {ny} | {state} | {seeds} |")


def main():
    measure = {"final": "D (m)", "auc": "D (m) AUC"}[sys.argv[1] if len(sys.argv) > 1 else "final"]
    if len(sys.argv) > 2 and sys.argv[2] == "sequential":
        return main_sequential(measure)
    print(f"| claim | condition | X - Y, {measure} [95 % CI] | Welch p | P(X > Y) | n | verdict | seeds per arm for 80 % power (more core-h) |")
    print("|---|---|---|---|---|---|---|---|")
    claims = {"screen": CLAIMS, "decide": DECIDE, "decide-avx2": DECIDE_AVX2}[sys.argv[2] if len(sys.argv) > 2 else "screen"]
    for claim, study, x, y in claims:
        for r, d, lo, hi, poi, verdict, nx, ny in comparison_rows(measure, study, x, y):
            seeds = seeds_needed(r)
            if verdict in ("ahead", "behind"):
                seeds = "decided"
            p = float(r["welch_p"])
            print(f"| {claim} | {r['condition']} | {d:+.1f} [{lo:+.1f}, {hi:+.1f}] | {p:.3f} | {poi:.2f} | {nx} v {ny} | {verdict} | {seeds} |")


if __name__ == "__main__":
    main()
