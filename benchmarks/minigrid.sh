#!/usr/bin/env bash
# PPO vs XGX on the paper's three MiniGrid tasks (Fig. 3): 3 seeds each, >= 500k frames per run.
# Resumable: re-running continues every run from its latest.pt. Results -> results/minigrid/.
#   usage: benchmarks/minigrid.sh [extra `xgx minigrid` options, e.g. --run.ppo.teacher-logprob sampled]
# Environment: OUT (run folder, default runs/minigrid_bench), RESULTS (default results/minigrid),
#              JOBS (parallel runs, default 2), FRAMES (default 500000).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/minigrid_bench}
RESULTS=${RESULTS:-results/minigrid}
JOBS=${JOBS:-2}
FRAMES=${FRAMES:-500000}
for env in empty fourrooms lava; do
  .venv/bin/xgx minigrid --env "$env" --algo ppo xgx --seeds 0 1 2 --frames "$FRAMES" \
    --jobs "$JOBS" --out-dir "$OUT" --resume "$@"
done
.venv/bin/python benchmarks/minigrid_table.py --runs "$OUT" --out "$RESULTS" \
  --command "benchmarks/minigrid.sh $*"
# -> $RESULTS/{table.md,summary.json,return_empty.png,return_fourrooms.png,return_lava.png}
#    $RESULTS/curves/{empty,fourrooms,lava}__{ppo,xgx}__{0,1,2}.csv
