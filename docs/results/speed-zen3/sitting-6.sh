#!/bin/bash
# Sixth sitting for issue 41 on the Zen 3 VM (AMD EPYC family 25 model 1, AVX2 + FMA), 2026-12-24,
# nothing else running: every row of the issue with the final binary. PyTorch 2.16 against
# before = ef1969a (the state every Zen 3 sitting started from), mid = 1396712 (main at the start
# of this day's fourth session) and after = 4e6e3d3 (+ engine::heap, the stride-2 split and merge
# on AVX2); all three compute the same bits (bit-identity.txt).
# Read before it ran: the 64 px `paper` criterion is read on the geometric mean, over the four
# rounds, of PyTorch's median (measured right before the binaries in each round) over the
# binary's criterion median; each round is printed. The binaries' order rotates each round.
# Output: sitting-6.txt.
cd /work/main
B=/work/bin/sit-ef1969a; M=/work/bin/head-1396712; A=/work/bin/head-4e6e3d3
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
ub() { echo "# $3"; RAYON_NUM_THREADS=$1 $3/update_step --bench "$2" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
for round in 1 2 3 4; do
  case $round in 1) O="$B $M $A";; 2) O="$A $B $M";; 3) O="$M $A $B";; 4) O="$A $M $B";; esac
  echo "## round $round, 64 px paper, 2 threads"
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
  for X in $O; do ub 2 "update HAVE paper 64px batch 128$" $X; done
done
for round in 1 2; do
  if [ $round = 2 ]; then O="$A $B"; else O="$B $A"; fi
  echo "## round $round, 64 px fused, 2 threads"
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2 --fused
  for X in $O; do ub 2 "update HAVE fused 64px batch 128$" $X; done
done
echo "## 32 px, 1 thread"
tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
for X in $A $B; do ub 1 "update HAVE (paper|fused) 32px sac-ae batch 32$" $X; done
tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3 --fused
echo "## 128 px paper, 2 threads"
tj $PY $T --res 128 --batch 128 --threads 2 --iters 5 --warmup 1
for X in $B $A; do ub 2 "update HAVE paper 128px batch 128$" $X; done
echo "## train_loop, 32 px, 1 thread"
for X in $A $B; do echo "# $X"; RAYON_NUM_THREADS=1 $X/train_loop --bench "32px sac-ae batch 32/as built" 2>&1 | grep -E "time:|thrpt:"; done
echo "## allocations per update (counts, not times)"
for X in $B $A; do echo "# $X"; RAYON_NUM_THREADS=1 $X/update_allocations --bench 2>&1 | grep -E "^update HAVE"; done
date -u +%FT%TZ
echo FINISHED
