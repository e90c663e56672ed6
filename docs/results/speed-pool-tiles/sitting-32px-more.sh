#!/bin/bash
# issue 41: PyTorch 2.16 vs mmrl e82fc11 at 32 px, one thread, three more rounds, study paused.
cd /work/main
PIDS=$(pgrep -f mmrl-e82fc11 | tr '\n' ' ')
kill -STOP $PIDS; trap "kill -CONT $PIDS" EXIT
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
for round in 1 2 3; do
  echo "## round $round torch 32px"
  $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
  $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3 --fused
  echo "## round $round mmrl e82fc11 32px"
  RAYON_NUM_THREADS=1 /work/bin/bench-v3/update_step-0a114eba6a422571 --bench "update HAVE (paper|fused) 32px sac-ae batch 32$" 2>&1 | grep -E "^update HAVE (paper|fused) 32px|time:"
done
date -u +%FT%TZ
