#!/bin/bash
# One sitting for issue 41: PyTorch vs mmrl before (af34461) / after (e82fc11), study paused.
cd /work/main
OUT=/tmp/sit3
PIDS=$(pgrep -f mmrl-d961a0c | tr '\n' ' ')
kill -STOP $PIDS; trap "kill -CONT $PIDS" EXIT
B=/work/bin/bench-wide; A=/work/bin/bench-v3
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ > $OUT/start
lscpu > $OUT/lscpu.txt
ub() { RAYON_NUM_THREADS=$1 $2/update_step-0a114eba6a422571 --bench "$3" 2>&1 | grep -E "^update|time:"; }
for round in 1 2; do
  echo "## round $round torch 32px" ; $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
  $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3 --fused
  echo "## round $round before 32px"; ub 1 $B "update HAVE (paper|fused) 32px sac-ae batch 32$"
  echo "## round $round after 32px"; ub 1 $A "update HAVE (paper|fused) 32px sac-ae batch 32$"
done
echo "## torch 64px"; $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
$PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2 --fused
echo "## before 64px"; ub 2 $B "update HAVE (paper|fused) 64px batch 128$"
echo "## after 64px"; ub 2 $A "update HAVE (paper|fused) 64px batch 128$"
echo "## train_loop before"; RAYON_NUM_THREADS=1 $B/train_loop-011fe07f8b3829df --bench "32px.*as built" 2>&1 | grep -E "time:|thrpt:|^train"
echo "## train_loop after"; RAYON_NUM_THREADS=1 $A/train_loop-011fe07f8b3829df --bench "32px.*as built" 2>&1 | grep -E "time:|thrpt:|^train"
echo "## allocations after"; RAYON_NUM_THREADS=1 $A/update_allocations-7e0e84bd51710115 --bench 2>&1 | tail -8
date -u +%FT%TZ > $OUT/end
