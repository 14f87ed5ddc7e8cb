#!/usr/bin/env bash
# Issue 17: LavaCrossing, PPO and XGX, 3 seeds, 500k frames each, re-trained on the shared rollout
# loop (xgx.algo.rollout) and compared with the committed curves of benchmarks/minigrid.sh
# (benchmarks/minigrid_rerun_check.py). Resumable (--resume: finished runs are kept). About 13
# minutes on 2 cores. Writes results/minigrid/lava_rerun_check.json.
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/xgx minigrid --env lava --algo ppo xgx --seeds 0 1 2 --frames 500000 --jobs 2 \
  --out-dir runs/lava_rerun --resume > /dev/null
.venv/bin/python benchmarks/minigrid_rerun_check.py --runs runs/lava_rerun --env lava \
  > results/minigrid/lava_rerun_check.json
cat results/minigrid/lava_rerun_check.json
