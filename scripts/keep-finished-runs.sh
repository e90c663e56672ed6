#!/usr/bin/env bash
# Keep the finished runs of a study that has not reached its next look, so that a fresh machine
# can resume it without retraining them: every run of STUDY_DIR with a summary.json that is not
# yet published under DEST_DIR/per-run/ is copied, with the files scripts/publish-results.sh
# publishes (config.toml, summary.json, eval.csv, metrics.csv, reused-from.txt; no checkpoints,
# no replay), into DEST_DIR/unpublished-runs/. No report is built and the published report is
# left alone (these runs are not in it). To resume on a fresh machine, copy both per-run/. and
# unpublished-runs/. into the study's output directory, then run the study's command again.
# Numbers are copied, never edited.
#   scripts/keep-finished-runs.sh runs-avx2/mini-decide docs/results/mini-decide-avx2
set -euo pipefail
# shellcheck source=run-files.sh
source "$(dirname "$0")/run-files.sh"
src=${1:?usage: keep-finished-runs.sh STUDY_DIR DEST_DIR}
dest=${2:?usage: keep-finished-runs.sh STUDY_DIR DEST_DIR}
[ -d "$dest/per-run" ] || { echo "error: $dest/per-run is missing (publish the study first)" >&2; exit 1; }
rm -rf "$dest/unpublished-runs"
kept=0
while IFS= read -r summary; do
  run=$(dirname "$summary")
  rel=${run#"$src"/}
  [ -f "$dest/per-run/$rel/summary.json" ] && continue
  copy_run_files "$run" "$dest/unpublished-runs/$rel"
  kept=$((kept + 1))
done < <(find "$src" -name summary.json -not -path '*/checkpoint*' | sort)
[ "$kept" -gt 0 ] || rmdir "$dest/unpublished-runs" 2>/dev/null || true
echo "kept $kept finished, unpublished run(s) of $src under $dest/unpublished-runs"
