#!/usr/bin/env bash
# Issue 6: from the same IL checkpoint and frame budget, (a) PPO fine-tuning, (b) (a) + the exploit
# module at inference, (c) XGX fine-tuning; each evaluated on the same validation episodes.
# The two trainings run side by side (one core each). Every step resumes.
set -euo pipefail
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
EPISODES=${EPISODES:-300}
FRAMES=${FRAMES:-120000}
OUT=results/objectnav/finetune
mkdir -p "$OUT"
resume() { [ -f "$1/latest.pt" ] && echo --resume; true; }
$XGX train --config configs/finetune_ppo.yaml --total-frames "$FRAMES" $(resume runs/train/ppo) \
  > runs/train_ppo.json 2> runs/train_ppo.log &
$XGX train --config configs/finetune_xgx.yaml --total-frames "$FRAMES" $(resume runs/train/xgx) \
  > runs/train_xgx.json 2> runs/train_xgx.log &
wait
cp runs/train/ppo/curve.csv "$OUT/curve_ppo.csv"
cp runs/train/xgx/curve.csv "$OUT/curve_xgx.csv"
ev() {  # name checkpoint exploit
  $XGX eval --agent policy --agent-option checkpoint=$2 exploit=$3 --split val --episodes "$EPISODES" \
    --camera 128 --no-progress --out-dir runs/eval/finetune_$1 --json > "$OUT/eval_$1.json"
}
ev a_ppo runs/train/ppo/latest.pt false &
ev b_ppo_exploit runs/train/ppo/latest.pt true &
wait
ev c_xgx runs/train/xgx/latest.pt true
# the start point (IL + exploit module) is results/objectnav/il/eval_exploit_true.json
.venv/bin/python benchmarks/finetune_report.py "$OUT"
