#!/usr/bin/env bash
# Ablations behind results/minigrid/ablations/ (3 seeds, 500k frames each, resumable):
#  1. the ratio denominator on teacher steps, on LavaCrossing: the explorer's sampled action
#     (released code), teacher steps masked out of the policy loss, and the behaviour policy's own
#     probability (the exploit module: 1), against the paper's executed-action default;
#  2. the behaviour denominator on FourRooms;
#  3. advantage normalisation off on Empty, for PPO and XGX (the PPO collapse after solving).
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS=${JOBS:-2}
FRAMES=${FRAMES:-500000}
run() {  # out-dir env algo... -- extra options
  local out=$1 env=$2; shift 2
  .venv/bin/xgx minigrid --env "$env" --seeds 0 1 2 --frames "$FRAMES" --jobs "$JOBS" \
    --out-dir "$out" --resume "$@"
}
run runs/ablate/lava_sampled lava --algo xgx --run.ppo.teacher-logprob sampled
run runs/ablate/lava_masked lava --algo xgx --run.ppo.mask-teacher
run runs/ablate/lava_behaviour lava --algo xgx --run.ppo.teacher-logprob behaviour
run runs/ablate/fourrooms_behaviour fourrooms --algo xgx --run.ppo.teacher-logprob behaviour
run runs/ablate/empty_noadvnorm empty --algo ppo xgx --run.ppo.no-normalize-advantages
for name in lava_sampled lava_masked lava_behaviour fourrooms_behaviour empty_noadvnorm; do
  .venv/bin/python benchmarks/minigrid_table.py --runs "runs/ablate/$name" \
    --out "results/minigrid/ablations/$name" --command "benchmarks/minigrid_ablations.sh ($name)"
done
# -> results/minigrid/ablations/lava_{sampled,masked,behaviour}/{table.md,summary.json,return_lava.png}
#    results/minigrid/ablations/lava_{sampled,masked,behaviour}/curves/lava__xgx__{0,1,2}.csv
#    results/minigrid/ablations/fourrooms_behaviour/{table.md,summary.json,return_fourrooms.png}
#    results/minigrid/ablations/fourrooms_behaviour/curves/fourrooms__xgx__{0,1,2}.csv
#    results/minigrid/ablations/empty_noadvnorm/{table.md,summary.json,return_empty.png}
#    results/minigrid/ablations/empty_noadvnorm/curves/empty__{ppo,xgx}__{0,1,2}.csv
