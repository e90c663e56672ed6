#!/bin/bash
# Seventh sitting for issue 41 on the Zen 3 VM (AMD EPYC family 25 model 1, AVX2 + FMA), 2026-12-24,
# right after sitting 6, nothing else running: the 32 px row again. Sitting 6 had one 32 px round,
# in which the after binary's `paper` update took 145 ms against 114 ms for before; an A/B right
# after it (ab32-after-sitting-6.txt, no PyTorch) gave after 104 / 115 / 146 ms against before
# 115 / 150 / 156 ms: this VM's swings, not the binary. Read before it ran: 32 px `paper` >= 1.3x
# on the geometric mean over three rounds of PyTorch's median (measured right before the
# binaries in each round) over the binary's criterion median. Binaries as sitting 6:
# before = ef1969a, after = 4e6e3d3; their order swaps each round. Output: sitting-7.txt.
cd /work/main
B=/work/bin/sit-ef1969a; A=/work/bin/head-4e6e3d3
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
ub() { echo "# $3"; RAYON_NUM_THREADS=$1 $3/update_step --bench "$2" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
for round in 1 2 3; do
  if [ $round = 2 ]; then O="$B $A"; else O="$A $B"; fi
  echo "## round $round, 32 px, 1 thread"
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3 --fused
  for X in $O; do ub 1 "update HAVE (paper|fused) 32px sac-ae batch 32$" $X; done
done
date -u +%FT%TZ
echo FINISHED
