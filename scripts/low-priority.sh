#!/usr/bin/env bash
# Run a command (a build, `cargo test`) at the lowest CPU priority beside training runs, so the
# trainers keep their cores. `nice -n 19` alone does not do it on Linux with autogroup scheduling
# (/proc/sys/kernel/sched_autogroup_enabled = 1, as on the project's VM): there CPU time is shared
# between sessions first, so a niced build started from another shell or session still takes a
# large share of the cores from a trainer started with `setsid` (here a busy loop under `setsid
# nice -n 19` got 7 s of CPU in 10 s beside a trainer and a build; under this script, under 1 s).
# This starts the command in a new session, sets that session's autogroup nice to 19
# (/proc/self/autogroup), then nices the command itself.
#   scripts/low-priority.sh cargo test --release --locked
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: low-priority.sh COMMAND [ARG...]" >&2; exit 2; }
exec setsid --wait bash -c '
  if [ -w /proc/self/autogroup ]; then echo 19 > /proc/self/autogroup; fi
  exec nice -n 19 "$@"' low-priority "$@"
