#!/usr/bin/env bash
# Copy a finished study's results into docs/results/<study>/ for committing: report.md,
# report.csv, comparisons.csv, plots/, and per run (under per-run/, since `runs/` is git-ignored) its
# config.toml, summary.json, eval.csv, metrics.csv (the training metrics every 100 steps, ~50 KB
# for 10k steps: what `mmrl report` draws the modality weights from and scripts/metric-table.sh
# reads, so a copy back into runs/ rebuilds the whole report) and, for a run adopted with
# `mmrl run --reuse`, reused-from.txt (no checkpoints, no replay, no event files or logs); a study
# run with `--until-decided` also its sequential.json (the plan and the looks taken), beside the
# runs in per-run/, so that scripts/republish-reports.sh rebuilds the report's sequential section.
# Numbers are copied, never edited.
#   scripts/publish-results.sh runs/calibration docs/results/calibration
set -euo pipefail
# shellcheck source=run-files.sh
source "$(dirname "$0")/run-files.sh"
src=${1:?usage: publish-results.sh STUDY_DIR DEST_DIR}
dest=${2:?usage: publish-results.sh STUDY_DIR DEST_DIR}
[ -f "$src/report.md" ] || { echo "error: $src/report.md is missing (run mmrl report $src first)" >&2; exit 1; }
mkdir -p "$dest"
cp "$src/report.md" "$src/report.csv" "$dest/"
[ -f "$src/comparisons.csv" ] && cp "$src/comparisons.csv" "$dest/"
rm -rf "$dest/plots"
cp -r "$src/plots" "$dest/plots"
runs=0
while IFS= read -r summary; do
  run=$(dirname "$summary")
  rel=${run#"$src"/}
  copy_run_files "$run" "$dest/per-run/$rel"
  runs=$((runs + 1))
done < <(find "$src" -name summary.json -not -path '*/checkpoint*' | sort)
if [ -f "$src/sequential.json" ]; then cp "$src/sequential.json" "$dest/per-run/"; fi
echo "published $runs run(s) and the report from $src to $dest"
