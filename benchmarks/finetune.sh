#!/usr/bin/env bash
# Issue 6: from the same IL checkpoint and frame budget, (a) PPO fine-tuning, (b) (a) + the exploit
# module at inference, (c) XGX fine-tuning; each evaluated on the same validation episodes, beside
# the IL start point with and without the exploit module.
# The two trainings run side by side (one core each). Every training resumes (--resume starts
# fresh where a run folder has no checkpoint yet); every evaluation
# whose JSON exists is skipped.
set -euo pipefail
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
EPISODES=${EPISODES:-400}
FRAMES=${FRAMES:-384000}
IL=${IL:-runs/il/cpu_frontier_all/latest.pt}
DATASET=data/objectnav/val_g6_100x4.json.gz
OUT=results/objectnav/finetune
mkdir -p "$OUT"
[ -f "$DATASET" ] || $XGX dataset make --split val --houses 100 --episodes-per-house 4 --out "$DATASET"
$XGX train --config configs/finetune_ppo.yaml --total-frames "$FRAMES" --resume \
  > runs/train_ppo.json 2> runs/train_ppo.log &
$XGX train --config configs/finetune_xgx.yaml --total-frames "$FRAMES" --resume \
  > runs/train_xgx.json 2> runs/train_xgx.log &
wait
cp runs/train/ppo/curve.csv "$OUT/curve_ppo.csv"
cp runs/train/xgx/curve.csv "$OUT/curve_xgx.csv"
ev() {  # name checkpoint exploit
  [ -s "$OUT/eval_$1.json" ] && return 0
  $XGX eval --agent policy --agent-option checkpoint=$2 exploit=$3 exploit_rules=paper --dataset "$DATASET" \
    --episodes "$EPISODES" --camera 128 --no-progress --overwrite --out-dir runs/eval/finetune_$1 --json --trace \
    > "$OUT/eval_$1.json.tmp" && mv "$OUT/eval_$1.json.tmp" "$OUT/eval_$1.json"
}
ev c_xgx runs/train/xgx/latest.pt true &
ev b_ppo_exploit runs/train/ppo/latest.pt true &
wait
ev il_exploit "$IL" true &
ev a_ppo runs/train/ppo/latest.pt false &
wait
ev il_alone "$IL" false
# the same agents with STOP left to the exploit module (explorer_stop=false; the explorer's own
# STOP is masked): how well each explorer leads to the goal, apart from when it calls STOP
ev c_xgx_nostop runs/train/xgx/latest.pt "true explorer_stop=false" &
ev b_ppo_exploit_nostop runs/train/ppo/latest.pt "true explorer_stop=false" &
wait
ev il_exploit_nostop "$IL" "true explorer_stop=false"
# XGX's per-episode records with their traces: the failure analysis and `xgx objectnav replay`
gzip -c runs/eval/finetune_c_xgx/episodes.jsonl > "$OUT/episodes_c_xgx.jsonl.gz"
.venv/bin/python benchmarks/finetune_report.py "$OUT"    # -> $OUT/{table.md,table.json,curves.png}
.venv/bin/python benchmarks/finetune_analysis.py "$OUT"  # -> $OUT/analysis.{md,json}
