#!/bin/bash
# Sitting for issue 41 on a Zen 3 VM (AMD EPYC family 25 model 1, AVX2 + FMA, no AVX-512; the
# update's numbers are the Zen 2 VM's, tests/update_pinned.rs): PyTorch 2.16 against mmrl at
# ef1969a (the fused Adam and one-pass soft update of 8c6294c / 938a4d7; same arithmetic as every
# commit since f33cf75). The mini-decide-avx2 study was stopped (SIGTERM, resumed from its
# checkpoints after); nothing else ran on the machine. Output: sitting.txt.
cd /work/main
A=/work/bin/sit-ef1969a
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
ub() { RAYON_NUM_THREADS=$1 $A/update_step --bench "$2" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
for round in 1 2; do
  echo "## round $round, 32 px, 1 thread"
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3 --fused
  ub 1 "update HAVE (paper|fused) 32px sac-ae batch 32$"
  echo "## round $round, 64 px, 2 threads"
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2 --fused
  ub 2 "update HAVE (paper|fused) 64px batch 128$"
done
echo "## 128 px paper, 2 threads"
tj $PY $T --res 128 --batch 128 --threads 2 --iters 5 --warmup 1
ub 2 "update HAVE paper 128px batch 128$"
echo "## train_loop, 32 px, 1 thread"
RAYON_NUM_THREADS=1 $A/train_loop --bench "32px sac-ae batch 32/as built" 2>&1 | grep -E "time:|thrpt:"
echo "## CPU use of the 64 px paper update, 2 threads (30 s of criterion's profile mode)"
RAYON_NUM_THREADS=2 perf stat -e task-clock $A/update_step --bench --profile-time 30 "update HAVE paper 64px batch 128$" 2>&1 | grep -E "task-clock|elapsed|CPUs"
echo "## flat profile, 64 px paper, 2 threads (perf record -F 300 -g, 30 s)"
RAYON_NUM_THREADS=2 perf record -F 300 -g -o /tmp/perf-64.data $A/update_step --bench --profile-time 30 "update HAVE paper 64px batch 128$" > /dev/null 2>&1
perf report -i /tmp/perf-64.data --no-children --sort symbol --stdio 2>/dev/null | grep -E "^\s+[0-9.]+%" | sed 's/ *-  *- *$//' > docs/results/speed-zen3/profile-64px.txt
date -u +%FT%TZ
echo FINISHED
