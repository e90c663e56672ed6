#!/usr/bin/env bash
# Rebuild every published study report (docs/results/<study>/report.md, report.csv,
# comparisons.csv, plots/) from its committed per-run files with today's `mmrl report`; nothing
# is retrained. A study whose README names a study file with a `[report]` section takes it
# from there (`--study`).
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
  file=$(grep -oE "examples/[a-z/_-]+\.toml" "$dir/README.md" 2>/dev/null | while read -r f; do
    [ -f "$f" ] && grep -q "^name = \"$study\"" "$f" && echo "$f"; done | head -1 || true)
  [ -n "$file" ] && args+=(--study "$file")
  echo "== $study ${file:+(from $file)}"
  "$mmrl" report "$work/$study" "${args[@]}" >/dev/null
  cp "$work/$study/report.md" "$work/$study/report.csv" "$work/$study/comparisons.csv" "$dir/"
  mkdir -p "$dir/plots"
  cp "$work/$study/plots/"* "$dir/plots/"
done
