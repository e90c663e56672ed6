#!/bin/bash
# One sitting for issue 41: PyTorch 2.16 vs mmrl's update before (AVX2 tiles) / after (AVX-512
# tiles), 32 px sac-ae batch 32, 1 thread; the training loop end to end; studies paused.
PIDS="$(pgrep -f mmrl-d961a0c)"; kill -STOP $PIDS; trap 'kill -CONT $PIDS' EXIT
mkdir -p /tmp/benchsit && cd /tmp/benchsit
date -u +%FT%TZ; lscpu | grep 'Model name'; grep -m1 -o 'cpu family.*' /proc/cpuinfo; uptime
ARGS="--warm-up-time 2 --measurement-time 8 --sample-size 20 --noplot"
for round in 1 2; do
  for sched in "" "--fused"; do
    echo "== round $round torch $sched"
    /work/venv/sb3/bin/python /work/shared/bench/torch_have_update.py --res 32 --batch 32 --threads 1 --encoder sac-ae --iters 15 --warmup 3 $sched 2>&1 | tail -1 | python3 -c "import json,sys; d=json.load(sys.stdin); print('torch', d['torch'], 'fused' if d['fused'] else 'paper', 'median', d['ms_per_update_median'], 'min', d['ms_min'], 'max', d['ms_max'])"
  done
  for side in prewide wide; do
    echo "== round $round mmrl $side"
    RAYON_NUM_THREADS=1 /work/bin/bench-$side/update_step-* --bench $ARGS 'update HAVE (paper|fused) 32px sac-ae batch 32$' 2>&1 | grep -E "^update HAVE (paper|fused) 32|time:"
  done
done
for side in prewide wide; do
  echo "== train_loop $side"
  /work/bin/bench-$side/train_loop-* --bench $ARGS 'as built' 2>&1 | grep -E "^train loop|time:|thrpt:"
done
date -u +%FT%TZ
