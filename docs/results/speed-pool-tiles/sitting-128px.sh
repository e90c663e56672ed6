#!/bin/bash
# issue 41: 128 px `paper` update before (af34461) / after (e82fc11), 2 threads, study paused.
cd /work/main
PIDS=$(pgrep -f mmrl-e82fc11 | tr '\n' ' ')
kill -STOP $PIDS; trap "kill -CONT $PIDS" EXIT
date -u +%FT%TZ
for b in /work/bin/bench-wide /work/bin/bench-v3; do
  echo "## $b"
  RAYON_NUM_THREADS=2 $b/update_step-0a114eba6a422571 --bench "update HAVE paper 128px batch 128$" --measurement-time 1 --sample-size 10 2>&1 | grep -E "^update HAVE paper 128px|time:"
done
date -u +%FT%TZ
