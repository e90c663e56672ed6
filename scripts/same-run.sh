#!/usr/bin/env bash
# Do two run directories hold the same results? Compares eval.csv byte for byte, metrics.csv
# without its timing rows (perf/*), and summary.json without the fields that name the directory
# or time the run ("dir", "seconds", "threads"). Exits 0 when all three agree, 1 otherwise.
#   scripts/same-run.sh runs/mini-main/HAVE/ClearNoon/seed-0 runs/mini-refusion/HAVE/ClearNoon/seed-0
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: $0 RUN_DIR RUN_DIR" >&2
  exit 2
fi
a=$1 b=$2
for dir in "$a" "$b"; do
  for f in eval.csv metrics.csv summary.json; do
    [ -f "$dir/$f" ] || { echo "$0: $dir/$f is missing (is the run finished?)" >&2; exit 2; }
  done
done
same=0
if cmp -s "$a/eval.csv" "$b/eval.csv"; then echo "eval.csv: identical"; else echo "eval.csv: differs"; same=1; fi
if diff -q <(grep -v ',perf/' "$a/metrics.csv") <(grep -v ',perf/' "$b/metrics.csv") >/dev/null; then
  echo "metrics.csv (without perf/*): identical"
else
  echo "metrics.csv (without perf/*): differs"
  same=1
fi
strip() { grep -Ev '^  "(dir|seconds|threads)":' "$1" | sed 's/,$//'; }
if diff -q <(strip "$a/summary.json") <(strip "$b/summary.json") >/dev/null; then
  echo "summary.json (without dir, seconds, threads): identical"
else
  echo "summary.json (without dir, seconds, threads): differs"
  same=1
fi
exit $same
