#!/usr/bin/env python3
"""The size of the report's deciding test (Welch's t, Satterthwaite degrees of freedom) and of two
alternatives, under normal data with no true difference, at n seeds per arm and a variance ratio
between the arms: the share of simulated studies whose two-sided p falls under alpha. Written
for docs/guides/statistics.md ("How often the verdicts are wrong"); needs numpy and scipy.

    python3 scripts/welch_size.py [studies per cell, default 200000]

Rules: `welch` (the report's), `hsu` (df = min(n_x, n_y) - 1, conservative for every variance
ratio), `welch1947` (Welch's own df, (v_x + v_y)^2 / (v_x^2 / (n_x + 1) + v_y^2 / (n_y + 1)) - 2).
"""
import sys

import numpy as np
from scipy import stats

STUDIES = int(sys.argv[1]) if len(sys.argv) > 1 else 200_000
rng = np.random.default_rng(20261225)
print(f"| n per arm | variance ratio | rule | size at 0.05 | size at 0.01 |")
print("|---|---|---|---|---|")
for n in (4, 5, 7, 10, 20):
    for ratio in (1, 4, 9, 25, 100):
        x = rng.normal(0.0, 1.0, (STUDIES, n))
        y = rng.normal(0.0, np.sqrt(ratio), (STUDIES, n))
        vx, vy = x.var(axis=1, ddof=1) / n, y.var(axis=1, ddof=1) / n
        t = np.abs((x.mean(axis=1) - y.mean(axis=1)) / np.sqrt(vx + vy))
        dfs = {
            "welch": (vx + vy) ** 2 / (vx**2 / (n - 1) + vy**2 / (n - 1)),
            "hsu": np.full(STUDIES, n - 1.0),
            "welch1947": (vx + vy) ** 2 / (vx**2 / (n + 1) + vy**2 / (n + 1)) - 2.0,
        }
        for rule, df in dfs.items():
            p = 2.0 * stats.t.sf(t, np.maximum(df, 1.0))
            print(f"| {n} | {ratio} | {rule} | {(p < 0.05).mean():.4f} | {(p < 0.01).mean():.4f} |")
