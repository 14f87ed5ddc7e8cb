#!/usr/bin/env bash
# DD-PPO scaling of `xgx train` (issue 6): steps/s with 1 and 2 processes on this 2-core machine,
# XGX mode, 4 environments per process at 128x128, a fresh cpu-preset policy. Run on an idle
# machine (check `uptime`); about 4 minutes.
#   sync:  each process steps its environments itself (one core per process)
#   async: environments in subprocesses (K=1 already uses both cores)
set -euo pipefail
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
OUT=results/objectnav/bench_train.json
{
  $XGX bench train --nproc 1 2 --vector sync --num-envs 4 --rollout-steps 32 --updates 6 --warmup-updates 2
  $XGX bench train --nproc 1 2 --vector async --num-envs 4 --rollout-steps 32 --updates 6 --warmup-updates 2
} | .venv/bin/python -c "import json,sys; rows=[json.loads(l) for l in sys.stdin if l.strip()]; print(json.dumps({'runs': rows, 'command': 'benchmarks/train_bench.sh'}, indent=2))" > "$OUT"
cat "$OUT"
