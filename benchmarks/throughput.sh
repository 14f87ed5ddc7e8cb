#!/usr/bin/env bash
# Throughput checks behind results/ (JSON), on an idle machine: check `uptime` first, the numbers
# are timings of this machine at that moment. About 2 minutes. The others: bench_env.json in
# benchmarks/objectnav.sh, bench_train.json in benchmarks/train_bench.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
# the MiniGrid PPO loop (collection + GAE + update), env steps/s
.venv/bin/xgx bench trainer --env empty --frames 100000 --json > results/minigrid/bench_trainer.json
# the exploit module's time per step (planning, house axes, box distance) on last-mile starts,
# under the rules it was measured with ('range'; clear-line's: benchmarks/clear_line.sh speed)
.venv/bin/xgx bench exploit --episodes 30 --exploit-rules range --json > results/objectnav/bench_exploit.json
