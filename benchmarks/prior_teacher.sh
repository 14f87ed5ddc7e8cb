#!/usr/bin/env bash
# Issue 21, the teacher route: the same imitation -> RL recipe as benchmarks/stop_owner.sh's (c),
# with a stronger teacher. The demonstrations' expert is the object-prior frontier with the stale
# frontier rule (`--agent frontier_object_prior --agent-option stale_steps=20`: 0.905 / 0.530 on
# val against frontier's 0.873 / 0.493, results/objectnav/inference/), and everything runs under
# the exploit module's defaults of today (clear_line). From the repo root on 2 CPU cores; every
# stage resumes (demonstration chunks, IL and RL checkpoints, evaluation folders).
# Results: results/objectnav/prior_teacher/.
#   benchmarks/prior_teacher.sh demos      # the expert on 2,320 training episodes (~25 min)
#   benchmarks/prior_teacher.sh demos-more # 3,500 more, of 700 other training houses (~35 min)
#   benchmarks/prior_teacher.sh il         # behaviour cloning, the paper's (explorer STOP), as
#                                          # stop_owner.sh's il_explorer; exported slim
#   benchmarks/prior_teacher.sh il-more    # the same on both folders (5,800 episodes)
#   benchmarks/prior_teacher.sh eval-il    # the IL start converted to stop_owner=exploit, val
#   benchmarks/prior_teacher.sh eval-il-more  # the same for il-more's
#   benchmarks/prior_teacher.sh scale NAME MINUTES  # one piece of a 1.536M-frame run
#                                          # (configs/scale_prior_teacher.yaml), resuming
#                                          # runs/train/prior_NAME or the committed latest.pt
#   benchmarks/prior_teacher.sh eval-scale NAME [val|test]  # a finished run, 400 episodes
#   benchmarks/prior_teacher.sh report     # table.md, table.json (prior_teacher_report.py)
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
DATA=data/objectnav/train_demos_g6_520x5.json.gz
DEMOS=runs/demos/object_prior_stale20_train
DATA_MORE=data/objectnav/train_demos_g6_520+700x5.json.gz  # training houses 520-1219
DEMOS_MORE=runs/demos/object_prior_stale20_train_more
VAL=data/objectnav/val_g6_100x4.json.gz
TEST=data/objectnav/test_g6_100x4.json.gz
OUT=results/objectnav/prior_teacher
EXPERT=(--expert frontier_object_prior --expert-option stale_steps=20)
mkdir -p "$OUT" "$OUT/test"

demos() {  # -> $OUT/demos.json
  [ -f "$DATA" ] || $XGX dataset make --split train --houses 520 --episodes-per-house 5 --out "$DATA"
  $XGX demos "${EXPERT[@]}" --dataset "$DATA" --camera 128 --episodes 2320 \
    --out-dir "$DEMOS" --jobs 2 --no-progress >"$OUT/demos.json"
}

demos_more() {  # -> $OUT/demos_more.json
  [ -f "$DATA_MORE" ] || $XGX dataset make --split train --first-house 520 --houses 700 \
    --episodes-per-house 5 --out "$DATA_MORE"
  $XGX demos "${EXPERT[@]}" --dataset "$DATA_MORE" --camera 128 --episodes 3500 \
    --out-dir "$DEMOS_MORE" --jobs "${JOBS:-2}" --no-progress >"$OUT/demos_more.json"
}

il_one() {  # name demo-folders...: BC, the paper's (explorer STOP), 10 epochs, both threads
  local name=$1 extra=()
  shift
  if [ $# -gt 1 ]; then extra=(--extra-demos "${@:2}"); fi
  $XGX il --demos "$1" "${extra[@]}" --run-dir "runs/il/prior_$name" --epochs 10 --threads 2 \
    --stop-owner explorer --exploit-steps keep --no-progress --resume >"$OUT/il_$name.json"
  cp "runs/il/prior_$name/curve.csv" "$OUT/il_${name}_curve.csv"
  .venv/bin/python -c 'import sys; from xgx.agents.policy_agent import export_policy as e; e(*sys.argv[1:])' \
    "runs/il/prior_$name/latest.pt" "$OUT/il_$name.pt"
}

il() {  # -> $OUT/il_explorer.json, $OUT/il_explorer_curve.csv, $OUT/il_explorer.pt
  il_one explorer "$DEMOS"
}

il_more() {  # -> $OUT/il_more_explorer.json, $OUT/il_more_explorer_curve.csv, $OUT/il_more_explorer.pt
  il_one more_explorer "$DEMOS" "$DEMOS_MORE"
}

eval400() {  # split name checkpoint options...: the policy agent with the exploit module
  local split=$1 name=$2 ckpt=$3 data=$VAL json=$OUT/eval_$2.json
  shift 3
  if [ "$split" = test ]; then data=$TEST json=$OUT/test/eval_$name.json; fi
  $XGX eval --agent policy --agent-option checkpoint="$ckpt" "$@" --dataset "$data" \
    --episodes 400 --camera 128 --jobs 2 --no-progress --resume \
    --out-dir "runs/eval/prior_teacher_${split}400_$name" --json >"$json"
  gzip -nc "runs/eval/prior_teacher_${split}400_$name/episodes.jsonl" >"${json%.json}_episodes.jsonl.gz"
}

eval_il() {  # name: the IL start converted to stop_owner=exploit, frontier's hand-over, val
  # -> $OUT/eval_il_explorer_as_exploit.json, $OUT/eval_il_explorer_as_exploit_episodes.jsonl.gz
  # -> $OUT/eval_il_more_explorer_as_exploit.json, $OUT/eval_il_more_explorer_as_exploit_episodes.jsonl.gz
  eval400 val "il_${1}_as_exploit" "$OUT/il_$1.pt" exploit=true exploit_rules=clear_line \
    stop_owner=exploit convert_stop=true handover=frontier
}

# NAME -> mode stop_owner teacher_logprob seed, as stop_owner.sh's SCALE
declare -A SCALE=(
  [xgx_exploit_behaviour_s0]="xgx exploit behaviour 0"
  [xgx_exploit_behaviour_s1]="xgx exploit behaviour 1"
  [xgx_explorer_executed_s0]="xgx explorer executed 0"
  [ppo_explorer_s0]="ppo explorer executed 0"
  [ppo_explorer_s1]="ppo explorer executed 1"
)
# -> $OUT/scale/xgx_exploit_behaviour_s0/{train.json,latest.pt,curve.csv,sessions.jsonl}
# -> $OUT/scale/more_xgx_exploit_behaviour_s0/{train.json,latest.pt,curve.csv,sessions.jsonl}

finished() {  # name
  grep -q '"finished": true' "$OUT/scale/$1/train.json" 2>/dev/null
}

scale() {  # name minutes: one piece of at most `minutes`; the committed checkpoint is replaced.
  # NAME is a key of SCALE (from il's start), or more_KEY (from il-more's)
  if finished "$1"; then echo "scale $1: finished" >&2; return 0; fi
  read -r mode owner logprob seed <<<"${SCALE[${1#more_}]}"
  local run=runs/train/prior_$1 resume=(--resume) start=$OUT/il_explorer.pt
  if [ "${1#more_}" != "$1" ]; then start=$OUT/il_more_explorer.pt; fi
  mkdir -p "$OUT/scale/$1" "$run"
  if [ ! -f "$run/latest.pt" ] && [ -f "$OUT/scale/$1/latest.pt" ]; then
    resume=(--resume "$OUT/scale/$1/latest.pt")  # a fresh machine: the committed checkpoint
  fi
  OMP_NUM_THREADS=1 .venv/bin/torchrun --nproc_per_node=2 --master_port=29534 -m xgx.cli train \
    --config configs/scale_prior_teacher.yaml --mode "$mode" --stop-owner "$owner" \
    --il-checkpoint "$start" --convert-stop --ppo.teacher-logprob "$logprob" \
    --seed "$seed" --run-dir "$run" --max-minutes "$2" --no-progress "${resume[@]}" >"$run/train.json"
  cp "$run/train.json" "$run/latest.pt" "$run/curve.csv" "$OUT/scale/$1/"
  .venv/bin/python benchmarks/log_piece.py "$OUT/scale/$1/train.json" "$OUT/scale/$1/sessions.jsonl"
}

eval_scale() {  # name split: with the exploit module (its defaults); a PPO run also without
  # -> $OUT/eval_scale_xgx_exploit_behaviour_s0.json, $OUT/eval_scale_xgx_exploit_behaviour_s0_episodes.jsonl.gz
  # -> $OUT/eval_scale_more_xgx_exploit_behaviour_s0.json, $OUT/eval_scale_more_xgx_exploit_behaviour_s0_episodes.jsonl.gz
  finished "$1" || { echo "eval-scale $1: not finished" >&2; return 1; }
  eval400 "$2" "scale_$1" "$OUT/scale/$1/latest.pt" exploit=true exploit_rules=clear_line
  local base=${1#more_}
  if [ "${base%%_*}" = ppo ]; then
    eval400 "$2" "scale_${1}_noexploit" "$OUT/scale/$1/latest.pt" exploit=false
  fi
}

case "${1:-}" in
  demos) demos ;;
  demos-more) demos_more ;;
  il) il ;;
  il-more) il_more ;;
  eval-il) eval_il explorer ;;
  eval-il-more) eval_il more_explorer ;;
  scale) scale "$2" "$3" ;;
  eval-scale) eval_scale "$2" "${3:-val}" ;;
  report) .venv/bin/python benchmarks/prior_teacher_report.py "$OUT" ;;  # -> $OUT/table.json, $OUT/table.md
  *) sed -n 2,21p "$0"; exit 2 ;;
esac
