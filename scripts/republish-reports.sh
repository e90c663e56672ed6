#!/usr/bin/env bash
# Rebuild every published study report (docs/results/<study>/report.md, report.csv,
# comparisons.csv, plots/) from its committed per-run files with today's `mmrl report`; nothing
# is retrained. A study whose README names the study file its runs came from (by the runs'
# `[study] name`) takes its `[report]` section from there (`--study`).
#
#   scripts/republish-reports.sh [path/to/mmrl]     (default: target/release/mmrl)
#
# Plots the new report cannot draw (modality weights of runs whose metrics.csv was not
# published) are left as they were; report.md links only what it drew.
set -euo pipefail
cd "$(dirname "$0")/.."
mmrl=${1:-target/release/mmrl}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for dir in docs/results/*/; do
  study=$(basename "$dir")
  [ -d "$dir/per-run" ] || continue
  mkdir -p "$work/$study"
  cp -r "$dir/per-run/." "$work/$study/"
  args=()
  # The study file is the one the README names whose `[study] name` is the runs' (a study re-run
  # under another directory name, e.g. mini-decide-avx2, keeps its file's name in its runs).
  config=$(find "$dir/per-run" -name config.toml -print -quit)
  name=$(awk '/^\[study\]/{s=1;next} /^\[/{s=0} s && /^name = /{gsub(/"/,"",$3); print $3; exit}' "$config")
  name=${name:-$study}
  file=$(grep -oE "examples/[a-z/_-]+\.toml" "$dir/README.md" 2>/dev/null | while read -r f; do
    [ -f "$f" ] && grep -q "^name = \"$name\"" "$f" && echo "$f"; done | head -1 || true)
  [ -n "$file" ] && args+=(--study "$file")
  echo "== $study ${file:+(from $file)}"
  "$mmrl" report "$work/$study" "${args[@]}" >/dev/null
  cp "$work/$study/report.md" "$work/$study/report.csv" "$work/$study/comparisons.csv" "$dir/"
  mkdir -p "$dir/plots"
  cp "$work/$study/plots/"* "$dir/plots/"
done
