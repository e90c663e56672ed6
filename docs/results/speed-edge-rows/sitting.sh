#!/bin/bash
# Sitting for issue 41 on the AVX2 VM (AMD EPYC family 23 model 49): PyTorch 2.16 vs mmrl before
# (f33cf75) / after (8ff603e: edge rows of the input gradient, the bias gradient's channel-wise
# sums). The mini-decide-avx2 study was stopped (SIGTERM, resumed from its checkpoints after);
# nothing else ran on the machine. Output: sitting.txt.
cd /work/main
B=/work/bin/before-f33cf75; A=/work/bin/after-8ff603e
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
ub() { RAYON_NUM_THREADS=$1 $2/update_step --bench "$3" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
echo "## per pass, SAC-AE 32 px, batch 32, min of 60 calls, 1 thread (ab_direct.rs)"
for round in 1 2; do for X in $B $A; do echo "$(basename $X): $(RAYON_NUM_THREADS=1 $X/ab_direct 60)"; done; done
for round in 1 2; do
  echo "## round $round, 32 px, 1 thread"
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3 --fused
  echo "# before"; ub 1 $B "update HAVE (paper|fused) 32px sac-ae batch 32$"
  echo "# after"; ub 1 $A "update HAVE (paper|fused) 32px sac-ae batch 32$"
done
echo "## train_loop, 32 px, 1 thread"
for X in $B $A; do echo "# $(basename $X)"; RAYON_NUM_THREADS=1 $X/train_loop --bench 2>&1 | grep -E "time:|thrpt:"; done
echo "## 64 px, 2 threads"
tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2 --fused
echo "# before"; ub 2 $B "update HAVE (paper|fused) 64px batch 128$"
echo "# after"; ub 2 $A "update HAVE (paper|fused) 64px batch 128$"
echo "## allocations per update, 1 thread"
for X in $B $A; do echo "# $(basename $X)"; RAYON_NUM_THREADS=1 $X/update_allocations --bench 2>&1 | tail -4; done
echo "## 128 px paper, 2 threads"
tj $PY $T --res 128 --batch 128 --threads 2 --iters 5 --warmup 1
echo "# before"; ub 2 $B "update HAVE paper 128px batch 128$"
echo "# after"; ub 2 $A "update HAVE paper 128px batch 128$"
date -u +%FT%TZ
echo FINISHED
