#!/bin/bash
# Third sitting for issue 41 on the Zen 3 VM (AMD EPYC family 25 model 1, AVX2 + FMA), 2026-12-24,
# after the mini-decide-avx2 study's look 3 had finished (nothing else running): what sitting 2
# left unmeasured with the final binary. PyTorch 2.16 against before = ef1969a (the state before
# this VM's two changes) and after = 53b5e89 (main at the end of 2026-12-23: gemm split of
# one-group conv passes, relu(conv(x)) as one node with selects, the ReLU mask in place). Same
# bits (bit-identity.txt). Output: sitting-3.txt, profile-64px-after-by-thread.txt.
cd /work/main
B=/work/bin/sit-ef1969a; A=/work/bin/final-53b5e89
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
ub() { echo "# $3"; RAYON_NUM_THREADS=$1 $3/update_step --bench "$2" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
echo "## 128 px paper, 2 threads"
tj $PY $T --res 128 --batch 128 --threads 2 --iters 5 --warmup 1
for X in $B $A; do ub 2 "update HAVE paper 128px batch 128$" $X; done
echo "## train_loop, 32 px, 1 thread, round 1 (before, after) and 2 (after, before)"
for X in $B $A $A $B; do echo "# $X"; RAYON_NUM_THREADS=1 $X/train_loop --bench "32px sac-ae batch 32/as built" 2>&1 | grep -E "time:|thrpt:"; done
for round in 1 2; do
  if [ $round = 1 ]; then O="$B $A"; else O="$A $B"; fi
  echo "## round $round, 64 px, 2 threads"
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
  for X in $O; do ub 2 "update HAVE paper 64px batch 128$" $X; done
done
echo "## CPU use of the 64 px paper update, 2 threads (10 s of criterion's profile mode)"
for X in $B $A; do echo "# $X"; RAYON_NUM_THREADS=2 perf stat -e task-clock $X/update_step --bench --profile-time 10 "update HAVE paper 64px batch 128$" 2>&1 | grep -E "task-clock|elapsed"; done
echo "## flat profile of after by thread, 64 px paper, 2 threads, 20 s at 400 Hz"
RAYON_NUM_THREADS=2 perf record -F 400 -g -s -o /tmp/perf-64-after-tid.data $A/update_step --bench --profile-time 20 "update HAVE paper 64px batch 128$" > /dev/null 2>&1
perf report -i /tmp/perf-64-after-tid.data --no-children --sort symbol --stdio -g none 2>/dev/null | grep -E "^\s+[0-9.]+%" | sed 's/ *-  *- *$//' > docs/results/speed-zen3/profile-64px-after.txt
python3 docs/results/speed-zen3/thread_profile.py /tmp/perf-64-after-tid.data | tee docs/results/speed-zen3/profile-64px-after-by-thread.txt
date -u +%FT%TZ
echo FINISHED
