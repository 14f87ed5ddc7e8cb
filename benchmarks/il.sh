#!/usr/bin/env bash
# The commands behind results/objectnav/il/ and results/objectnav/experts/ (issue 5), from the
# repo root on 2 CPU cores. Every evaluation with an exploit module uses the paper's rules
# (exploit_rules=paper), as when these results were measured. Wall times here: dataset 70 s;
# demonstrations ~90 min (2 processes); behaviour cloning see results/objectnav/il/il_summary.json;
# each 200-episode evaluation ~10 min.
# Every step resumes: rerunning the script continues where it stopped.
set -euo pipefail
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
DATA=data/objectnav/train_demos_g6_520x5.json.gz
DEMOS=runs/demos/frontier_train
EPISODES=${EPISODES:-2320}   # 145 chunks of 16 episodes: >= 2000 successful at the expert's 0.87
RUN=runs/il/cpu_frontier
OUT=results/objectnav/il
mkdir -p "$OUT" results/objectnav/experts

# the experts on 200 validation episodes (camera 128x128, the demonstrations' camera)
for agent in frontier shortest_path; do
  $XGX eval --agent $agent --split val --episodes 200 --camera 128 --no-progress \
    $( [ $agent = frontier ] && echo --agent-option exploit_rules=paper ) \
    --overwrite --out-dir runs/eval/${agent}_val200_128 --json > results/objectnav/experts/${agent}_val200.json
done

# 2600 training episodes from 520 training houses; frontier demonstrations of the first $EPISODES
# (recorded when the frontier expert's exploit module had the paper's rules, now
# exploit_rules=paper; `xgx demos` records with the module's current defaults)
[ -f "$DATA" ] || $XGX dataset make --split train --houses 520 --episodes-per-house 5 --out "$DATA"
$XGX demos --expert frontier --dataset "$DATA" --camera 128 --episodes "$EPISODES" \
  --out-dir "$DEMOS" --jobs 2

# behaviour cloning (cpu preset: 64x64 RGB-D); held-out accuracy on 5% of the demonstrations
$XGX il --demos "$DEMOS" --run-dir "$RUN" --epochs ${IL_EPOCHS:-10} --threads 2 \
  --resume \
  > "$OUT/il_summary.json"
cp "$RUN/curve.png" "$OUT/curve.png"
cp "$RUN/curve.csv" "$OUT/curve.csv"

# the IL agent on 200 validation episodes, alone and with the exploit module (delta 2.5 m)
for exploit in false true; do
  $XGX eval --agent policy --agent-option checkpoint=$RUN/latest.pt exploit=$exploit exploit_rules=paper \
    --split val --episodes 200 --camera 128 --no-progress \
    --overwrite --out-dir runs/eval/il_exploit_${exploit}_val200 --json > "$OUT/eval_exploit_${exploit}.json"
done
# ... and with the exploit module alone allowed to call STOP (as in the frontier demonstrations)
$XGX eval --agent policy --agent-option checkpoint=$RUN/latest.pt exploit=true explorer_stop=false exploit_rules=paper \
  --split val --episodes 200 --camera 128 --no-progress \
  --overwrite --out-dir runs/eval/il_exploit_true_nostop_val200 --json > "$OUT/eval_exploit_true_explorer_stop_false.json"

# the same training on all 2,019 successful demonstrations (no held-out episodes), and its
# evaluations: results/objectnav/il/all_demos/
ALL=runs/il/cpu_frontier_all
mkdir -p "$OUT/all_demos"
$XGX il --demos "$DEMOS" --run-dir "$ALL" --epochs ${IL_EPOCHS:-10} --threads 2 --val-fraction 0 \
  --resume > "$OUT/all_demos/il_summary.json"
cp "$ALL/curve.png" "$OUT/all_demos/curve.png"
cp "$ALL/curve.csv" "$OUT/all_demos/curve.csv"
ilall() {  # name options...
  local name=$1; shift
  $XGX eval --agent policy --agent-option checkpoint=$ALL/latest.pt "$@" exploit_rules=paper --split val --episodes 200 \
    --camera 128 --no-progress --overwrite --out-dir runs/eval/ilall_$name --json > "$OUT/all_demos/eval_$name.json"
}
ilall exploit_true exploit=true
ilall exploit_true_explorer_stop_false exploit=true explorer_stop=false
ilall exploit_false exploit=false
