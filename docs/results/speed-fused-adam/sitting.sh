#!/bin/bash
# Sitting for issue 41 on the AVX2 VM (AMD EPYC family 23 model 49): PyTorch 2.16 vs mmrl before
# (4311c8a) / after: the fused Adam and soft update alone, and with glibc's malloc thresholds raised.
# Both "after" columns are one binary: GLIBC_TUNABLES naming a malloc tunable (here arena_test at
# its default, 8) makes `engine::malloc::keep_freed_memory` leave malloc as it is; "before" runs
# under the same variable. The mini-decide-avx2 study was stopped (SIGTERM, resumed from its
# checkpoints after); nothing else ran on the machine. Output: sitting.txt.
cd /work/main
B=/work/bin/before-4311c8a; A=/work/bin/after-soft
PY=/work/venv/sb3/bin/python; T=../shared/bench/torch_have_update.py
U=glibc.malloc.arena_test=8
date -u +%FT%TZ
ub() { GLIBC_TUNABLES=$4 RAYON_NUM_THREADS=$1 $2/update_step --bench "$3" 2>&1 | grep -E "^update HAVE (paper|fused) (32|64|128)px|time:"; }
tj() { "$@" 2>&1 | tail -1 | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); print('torch', 'fused' if d['fused'] else 'paper', d['res'], 'px: median', d['ms_per_update_median'], 'ms, min', d['ms_min'], 'max', d['ms_max'])"; }
three() { # threads filter
  echo "# before"; ub $1 $B "$2" $U
  echo "# after, fused Adam + soft update"; ub $1 $A "$2" $U
  echo "# after, fused Adam + soft update + malloc thresholds"; ub $1 $A "$2" ""
}
for round in 1 2; do
  echo "## round $round, 32 px, 1 thread"
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3
  tj $PY $T --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3 --fused
  three 1 "update HAVE (paper|fused) 32px sac-ae batch 32$"
done
echo "## train_loop, 32 px, 1 thread"
tl() { echo "# $3"; GLIBC_TUNABLES=$2 RAYON_NUM_THREADS=1 $1/train_loop --bench "32px sac-ae batch 32/as built" 2>&1 | grep -E "time:|thrpt:"; }
tl $B $U before; tl $A $U "after, fused Adam + soft update"; tl $A "" "after, fused Adam + soft update + malloc thresholds"
echo "## 64 px, 2 threads"
tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2
tj $PY $T --res 64 --batch 128 --threads 2 --iters 5 --warmup 2 --fused
three 2 "update HAVE (paper|fused) 64px batch 128$"
echo "## 128 px paper, 2 threads"
tj $PY $T --res 128 --batch 128 --threads 2 --iters 5 --warmup 1
three 2 "update HAVE paper 128px batch 128$"
echo "## flat profiles, 32 px paper, 1 thread (perf record -F 700 -g, 15 s each)"
for X in "$B $U before" "$A $U after-fused" "$A - after-fused-malloc"; do set -- $X
  t=$2; [ "$t" = - ] && t=
  GLIBC_TUNABLES=$t RAYON_NUM_THREADS=1 perf record -F 700 -g -o /tmp/perf-$3.data $1/update_step --bench --profile-time 15 "update HAVE paper 32px sac-ae batch 32$" > /dev/null 2>&1
  perf report -i /tmp/perf-$3.data --no-children --sort symbol --stdio 2>/dev/null | grep -E "^\s+[0-9.]+%" | sed 's/ *-  *- *$//' > docs/results/speed-fused-adam/profile-32px-$3.txt
done
date -u +%FT%TZ
echo FINISHED
