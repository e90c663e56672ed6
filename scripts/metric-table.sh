#!/usr/bin/env bash
# A markdown table of training metrics from a study's runs: for each variant, the mean over its
# seeds of each metric at each step (metrics.csv is logged every 100 steps; a step with no row
# is left blank). Numbers come straight from the runs' metrics.csv files.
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
  files=$(ls "$vdir$condition"/seed-*/metrics.csv 2>/dev/null || true)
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
