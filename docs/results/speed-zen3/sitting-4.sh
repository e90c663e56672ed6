#!/bin/bash
# Fourth sitting for issue 41 on the Zen 3 VM (AMD EPYC family 25 model 1, AVX2 + FMA), 2026-12-24,
# with the mini-decide-avx2 study stopped (nothing else running): PyTorch 2.16 against before =
# 53b5e89 (sitting 3's after) and after = 4156169 (+ engine::conv::zeroed, col2im and im2col of
# one-group passes on every thread; the same bits, bit-identity.txt). Three rounds at 64 px, the
# order of the two binaries swapped each round; one round each of 32 px, 64 px fused and 128 px.
# Output: sitting-4.txt, profile-64px-after4-by-thread.txt.
cd /work/main
B=/work/bin/final-53b5e89; A=/work/bin/im2col-spread
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
ub() { echo "# $3"; RAYON_NUM_THREADS=$1 $3/update_step --bench "$2" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
for round in 1 2 3; do
  if [ $round = 2 ]; then O="$A $B"; else O="$B $A"; fi
  echo "## round $round, 64 px paper, 2 threads"
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
  for X in $O; do ub 2 "update HAVE paper 64px batch 128$" $X; done
done
echo "## 64 px fused, 2 threads"
tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2 --fused
for X in $B $A; do ub 2 "update HAVE fused 64px batch 128$" $X; done
echo "## 32 px, 1 thread"
tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
for X in $A $B; do ub 1 "update HAVE (paper|fused) 32px sac-ae batch 32$" $X; done
echo "## 128 px paper, 2 threads"
tj $PY $T --res 128 --batch 128 --threads 2 --iters 5 --warmup 1
for X in $B $A; do ub 2 "update HAVE paper 128px batch 128$" $X; done
echo "## train_loop, 32 px, 1 thread (before, after)"
for X in $B $A; do echo "# $X"; RAYON_NUM_THREADS=1 $X/train_loop --bench "32px sac-ae batch 32/as built" 2>&1 | grep -E "time:|thrpt:"; done
echo "## CPU use of the 64 px paper update, 2 threads (10 s of criterion's profile mode)"
for X in $B $A; do echo "# $X"; RAYON_NUM_THREADS=2 perf stat -e task-clock $X/update_step --bench --profile-time 10 "update HAVE paper 64px batch 128$" 2>&1 | grep -E "task-clock|elapsed"; done
echo "## by thread, after, 64 px paper, 2 threads, 20 s at 400 Hz"
RAYON_NUM_THREADS=2 perf record -F 400 -g -s -o /tmp/perf-64-after4.data $A/update_step --bench --profile-time 20 "update HAVE paper 64px batch 128$" > /dev/null 2>&1
python3 docs/results/speed-zen3/thread_profile.py /tmp/perf-64-after4.data | tee docs/results/speed-zen3/profile-64px-after4-by-thread.txt
date -u +%FT%TZ
echo FINISHED
