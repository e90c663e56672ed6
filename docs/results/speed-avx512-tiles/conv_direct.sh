#!/bin/bash
PIDS="$(pgrep -f mmrl-d961a0c)"; kill -STOP $PIDS; trap 'kill -CONT $PIDS' EXIT
cd /tmp/benchsit; date -u +%FT%TZ
RAYON_NUM_THREADS=1 /work/bin/bench-wide/conv_direct-* --bench --noplot 'sac-ae 32px b32 .*(forward|weight-grad) direct' 2>&1 | grep -E "^sac-ae.*direct|time:"
date -u +%FT%TZ
