#!/bin/bash
# Fifth sitting for issue 41 on the Zen 3 VM (AMD EPYC family 25 model 1, AVX2 + FMA), 2026-12-24,
# right after the refusion study's last look (nothing else running): PyTorch 2.16 against before =
# 53b5e89 (sitting 3's after) and after = 1396712 (4156169's one-group copies on every thread +
# ac059a0's im2col through channel_patches; the same bits, bit-identity.txt). Short (the
# session's end was near): only the two rows sitting 4 left in doubt, 64 px `paper` and 64 px
# `fused`, two rounds each, the order of the two binaries swapped between rounds.
# Output: sitting-5.txt.
cd /work/main
B=/work/bin/final-53b5e89; A=/work/bin/head-1396712
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
ub() { echo "# $3"; RAYON_NUM_THREADS=$1 $3/update_step --bench "$2" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
for round in 1 2; do
  if [ $round = 2 ]; then O="$A $B"; else O="$B $A"; fi
  echo "## round $round, 64 px paper, 2 threads"
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
  for X in $O; do ub 2 "update HAVE paper 64px batch 128$" $X; done
  echo "## round $round, 64 px fused, 2 threads"
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2 --fused
  for X in $O; do ub 2 "update HAVE fused 64px batch 128$" $X; done
done
date -u +%FT%TZ
echo FINISHED
