#!/bin/bash
# Second sitting for issue 41 on the AVX2 VM: PyTorch 2.16 vs mmrl before (7caa7d6) / after (2b9309c:
# row phases + reused scratch buffers). Nothing else ran on the machine. Output: sitting2.txt.
cd /work/main
B=/work/bin/before-7caa7d6; A=/work/bin/after-2b9309c
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
ub() { RAYON_NUM_THREADS=$1 $2/update_step-0a114eba6a422571 --bench "$3" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
echo "## per pass, conv4 64 px im2col route, min of 12 calls, 1 thread (ab_conv.rs)"
for round in 1 2; do for X in $B $A; do echo "$(basename $X): $(RAYON_NUM_THREADS=1 $X/ab_conv 12 | tr '\n' ' ')"; done; done
for round in 1 2; do
  echo "## round $round, 32 px, 1 thread"
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3 --fused
  echo "# before"; ub 1 $B "update HAVE (paper|fused) 32px sac-ae batch 32$"
  echo "# after"; ub 1 $A "update HAVE (paper|fused) 32px sac-ae batch 32$"
done
for round in 1 2; do
  echo "## round $round, 64 px, 2 threads"
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2 --fused
  echo "# before"; ub 2 $B "update HAVE (paper|fused) 64px batch 128$"
  echo "# after"; ub 2 $A "update HAVE (paper|fused) 64px batch 128$"
done
echo "## allocations per update, 1 thread"
for X in $B $A; do echo "# $X"; RAYON_NUM_THREADS=1 $X/update_allocations-7e0e84bd51710115 --bench 2>&1 | tail -4; done
echo "## 128 px paper, 2 threads"
tj $PY $T --res 128 --batch 128 --threads 2 --iters 5 --warmup 1
echo "# before"; ub 2 $B "update HAVE paper 128px batch 128$"
echo "# after"; ub 2 $A "update HAVE paper 128px batch 128$"
date -u +%FT%TZ
