#!/bin/bash
# Second sitting for issue 41 on the Zen 3 VM (AMD EPYC family 25 model 1, AVX2 + FMA), short (the
# session's end was near): PyTorch 2.16 against before = ef1969a (the last sitting's state) and
# after = 048d244 (built from its source just before the commit: gemm's split of one-group conv
# passes + relu(conv(x)) as one node, its ReLU loops as selects). Same bits. The mini-decide-avx2
# study was stopped after its look 2; nothing else ran. Output: sitting-2.txt.
cd /work/main
B=/work/bin/sit-ef1969a; A=/work/bin/relu2
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
date -u +%FT%TZ
ub() { echo "# $3"; RAYON_NUM_THREADS=$1 $3/update_step --bench "$2" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
for round in 1 2; do
  if [ $round = 1 ]; then O="$B $A"; else O="$A $B"; fi
  echo "## round $round, 64 px, 2 threads"
  tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
  for X in $O; do ub 2 "update HAVE paper 64px batch 128$" $X; done
  echo "## round $round, 32 px, 1 thread"
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
  for X in $O; do ub 1 "update HAVE (paper|fused) 32px sac-ae batch 32$" $X; done
done
echo "## CPU use of the 64 px paper update, 2 threads (10 s of criterion's profile mode)"
for X in $B $A; do echo "# $X"; RAYON_NUM_THREADS=2 perf stat -e task-clock $X/update_step --bench --profile-time 10 "update HAVE paper 64px batch 128$" 2>&1 | grep -E "task-clock|elapsed"; done
echo "## flat profile of after, 32 px paper, 1 thread, 10 s"
RAYON_NUM_THREADS=1 perf record -F 700 -g -o /tmp/perf-32-after.data $A/update_step --bench --profile-time 10 "update HAVE paper 32px sac-ae batch 32$" > /dev/null 2>&1
perf report -i /tmp/perf-32-after.data --no-children --sort symbol --stdio 2>/dev/null | grep -E "^\s+[0-9.]+%" | sed 's/ *-  *- *$//' > docs/results/speed-zen3/profile-32px-after.txt
date -u +%FT%TZ
echo FINISHED
