# Sourced by scripts/publish-results.sh and scripts/keep-finished-runs.sh: the files of a
# finished run that are published (config.toml, summary.json, eval.csv, metrics.csv and, for a
# run adopted with `mmrl run --reuse`, reused-from.txt; no checkpoints, no replay, no event files
# or logs), and the copy of them.
#   copy_run_files RUN_DIR DEST_DIR   (DEST_DIR is created)
copy_run_files() {
  mkdir -p "$2"
  local f
  for f in config.toml summary.json eval.csv metrics.csv reused-from.txt; do
    if [ -f "$1/$f" ]; then cp "$1/$f" "$2/"; fi
  done
}
