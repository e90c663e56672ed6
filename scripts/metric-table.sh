#!/usr/bin/env bash
# A markdown table of training metrics from a study's runs: for each variant, the mean over its
# seeds of each metric at each step (metrics.csv is logged every 100 steps; a step with no row
# is left blank). Numbers come straight from the finished runs' metrics.csv files (PARTIAL=1: also
# those of runs still training).
#   scripts/metric-table.sh STUDY_DIR CONDITION "values/q_global losses/actor_loss" "2000 5000 10000"
set -euo pipefail
if [ $# -ne 4 ]; then
  echo "usage: $0 STUDY_DIR CONDITION \"METRIC ...\" \"STEP ...\"" >&2
  exit 2
fi
study=$1 condition=$2 metrics=$3 steps=$4
[ -d "$study" ] || { echo "$0: no study directory $study" >&2; exit 1; }
header="| variant | metric |"
rule="|---|---|"
for s in $steps; do header="$header $s |"; rule="$rule---|"; done
echo "$header"
echo "$rule"
for vdir in "$study"/*/; do
  variant=$(basename "$vdir")
  # Finished runs only (those with a summary.json): a run still training would change n at the
  # steps it has reached. PARTIAL=1 includes them.
  files=""
  for f in "$vdir$condition"/seed-*/metrics.csv; do
    [ -f "$f" ] || continue
    if [ -f "$(dirname "$f")/summary.json" ] || [ "${PARTIAL:-0}" = 1 ]; then files="$files $f"; fi
  done
  [ -n "$files" ] || continue
  for m in $metrics; do
    row=$(awk -F, -v metric="$m" -v steps="$steps" '
      BEGIN { n = split(steps, want, " ") }
      $2 == metric { sum[$1] += $3; count[$1] += 1 }
      END {
        line = ""
        for (i = 1; i <= n; i++) {
          s = want[i]
          line = line (count[s] ? sprintf(" %.3g (%d) |", sum[s] / count[s], count[s]) : "  |")
        }
        print line
      }' $files)
    [ "$row" = "$(printf '  |%.0s' $steps)" ] && continue
    echo "| $variant | \`$m\` |$row"
  done
done
