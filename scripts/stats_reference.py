#!/usr/bin/env python3
"""Reference values for mmrl's report statistics (src/stats), from rliable and scipy.

Run once, in a venv with `pip install rliable scipy numpy`:

    pip install rliable==1.2.0 "pandas<3" scipy numpy   # arch (rliable's bootstrap) fails on pandas 3
    python3 scripts/stats_reference.py > tests/data/stats_reference.json

The Rust tests (tests/stats_reference.rs) read the JSON; they need no Python. Exact quantities
(mean, sample std, IQM, Welch's t / df / p, the probability of improvement) must match to
rounding; bootstrap intervals are random in both implementations (numpy's generator here,
ChaCha8 there), so they must agree to a tolerance the test states.
"""
import json

import numpy as np
import scipy
import scipy.stats
from importlib.metadata import version
from rliable import library as rly
from rliable import metrics

REPS = 50_000

# (name, x, y): seed values of two arms on one condition. Sizes from 3 (the studies' today) to 10.
CASES = [
    ("mini-main HAVE vs GVE ClearNoon D", [134.3, 180.1, 195.3], [71.2, 97.9, 79.6]),
    ("3 vs 3 overlapping", [86.4, 61.0, 111.8], [98.6, 120.1, 77.2]),
    ("4 vs 4", [10.0, 12.5, 9.0, 14.0], [8.0, 11.0, 7.5, 9.5]),
    ("5 vs 5 with ties", [1.0, 2.0, 2.0, 3.0, 5.0], [2.0, 2.0, 1.0, 0.5, 4.0]),
    ("7 vs 6", [203.1, 147.6, 258.5, 180.0, 99.9, 221.4, 175.5], [86.4, 61.0, 111.8, 95.0, 70.2, 140.3]),
    ("10 vs 10", list(np.round(np.linspace(0, 9, 10) ** 1.5, 3)), list(np.round(np.linspace(2, 8, 10), 3))),
]


def interval(score_dict, func):
    points, cis = rly.get_interval_estimates(score_dict, func, reps=REPS)
    name = next(iter(score_dict))
    return {"point": float(np.squeeze(points[name])), "lo": float(np.squeeze(cis[name][0])), "hi": float(np.squeeze(cis[name][1]))}


def main():
    np.random.seed(0)
    out = {
        "generator": f"scripts/stats_reference.py (rliable {version('rliable')}, arch {version('arch')}, scipy {scipy.__version__}, numpy {np.__version__}, reps {REPS})",
        "cases": [],
    }
    for name, x, y in CASES:
        xa, ya = np.array(x, dtype=float)[:, None], np.array(y, dtype=float)[:, None]
        t = scipy.stats.ttest_ind(x, y, equal_var=False)
        case = {
            "name": name,
            "x": [float(v) for v in x],
            "y": [float(v) for v in y],
            "mean_x": float(np.mean(x)),
            "std_x": float(np.std(x, ddof=1)),
            "iqm_x": float(metrics.aggregate_iqm(xa)),
            "welch_t": float(t.statistic),
            "welch_df": float(t.df),
            "welch_p": float(t.pvalue),
            "improvement": float(metrics.probability_of_improvement(xa, ya)),
            "mean_ci_x": interval({"x": xa}, lambda s: np.array([metrics.aggregate_mean(s)])),
            "improvement_ci": interval({"xy": [xa, ya]}, lambda a, b: np.array([metrics.probability_of_improvement(a, b)])),
            "difference_ci": interval({"xy": [xa, ya]}, lambda a, b: np.array([np.mean(a) - np.mean(b)])),
        }
        if len(x) >= 4:
            case["iqm_ci_x"] = interval({"x": xa}, lambda s: np.array([metrics.aggregate_iqm(s)]))
        out["cases"].append(case)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
