#!/usr/bin/env bash
# STOP ownership through imitation and RL (issue 21), from the repo root on 2 CPU cores. Every
# stage resumes (demonstration chunks, IL and RL checkpoints, evaluation folders): rerun the
# same stage to continue where it stopped. Results: results/objectnav/stop_owner/.
# Every stage runs the exploit module with the rules the study trained with, 'range' (the module's
# defaults until the clear-line study; results made before it record them as 'default'), unless
# it says clear_line (the defaults since: `clear-line`, RULES).
#   benchmarks/stop_owner.sh demos       # frontier demonstrations with teacher flags (~30 min)
#   benchmarks/stop_owner.sh il          # behaviour cloning: explorer, exploit keep / drop
#   benchmarks/stop_owner.sh eval-il     # the IL agents on the 400 val episodes
#   benchmarks/stop_owner.sh export-il   # the RL runs' start, slim, committed (il_explorer.pt)
#   benchmarks/stop_owner.sh export-start  # it converted to stop_owner=exploit: xgx train's default
#   benchmarks/stop_owner.sh screen NAME # one RL screening run (see SCREEN below), 2 processes,
#                                        # then its evaluation on the 400 val episodes
#   benchmarks/stop_owner.sh screen-all  # every screening run, in the order of screen_all
#   benchmarks/stop_owner.sh eval-screen NAME  # (again) the evaluation of a screening run
#   benchmarks/stop_owner.sh screen2 NAME  # the same run with the second round's fine-tuning
#                                        # dynamics (configs/screen_stop_owner_v2.yaml), then its
#                                        # evaluation; runs/train/screen2_NAME
#   benchmarks/stop_owner.sh screen2-all # the second round's runs, in the order of screen2_all
#   benchmarks/stop_owner.sh scale NAME MINUTES  # one piece (at most MINUTES) of a scaled run
#                                        # (configs/scale_stop_owner.yaml, 1.536M frames): resumes
#                                        # runs/train/scale_NAME, or on a fresh machine the
#                                        # committed $OUT/scale/NAME/latest.pt, and replaces it
#   benchmarks/stop_owner.sh scale-all MINUTES   # a piece of each scaled run, in order
#   benchmarks/stop_owner.sh queue MINUTES   # within MINUTES: the scaled runs in order, each
#                                        # continued until finished, then evaluated on val
#   benchmarks/stop_owner.sh eval-scale NAME [val|test [RULES]]  # a finished scaled run on the
#                                        # 400 val episodes (or the 400 test ones: the final table
#                                        # only); a PPO run also without the exploit module, row
#                                        # (a); RULES the exploit module's rule set (range, or
#                                        # clear_line: evaluations named NAME_clear_line)
#   benchmarks/stop_owner.sh eval-scale-all [val|test [RULES]]  # every finished scaled run
#   benchmarks/stop_owner.sh test-refs   # the RL start and frontier (both hand-overs) on test
#   benchmarks/stop_owner.sh clear-line [val|test]  # Table 2's rows with an exploit module and
#                                        # its references again, exploit_rules=clear_line
#   benchmarks/stop_owner.sh final-test [NAME]  # the final table's test columns: clear-line
#                                        # test and row (a) (no exploit module) on the test
#                                        # episodes; NAME: only that finished run's rows
#   benchmarks/stop_owner.sh greedy      # (c) seed 0 with argmax actions on val (clear-line)
#   benchmarks/stop_owner.sh handover    # each agent under the other's hand-over (the round-2
#                                        # XGX screen with frontier's, frontier with XGX's)
#   benchmarks/stop_owner.sh analysis    # what the explorer learned (item 4): frontier and the
#                                        # IL start re-evaluated with the trace facts, then
#                                        # benchmarks/explorer_analysis.py over them and the RL runs
#   benchmarks/stop_owner.sh report      # table.md, table.json, curves.png
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
DATA=data/objectnav/train_demos_g6_520x5.json.gz
DEMOS=runs/demos/frontier_train_v2
VAL=data/objectnav/val_g6_100x4.json.gz  # the 400 val episodes of every ObjectNav table
TEST=data/objectnav/test_g6_100x4.json.gz  # 400 test-split episodes: the final table only
OUT=results/objectnav/stop_owner
mkdir -p "$OUT"

demos() {
  # 2,600 training episodes of 520 training houses; the frontier expert (ground-truth semantics,
  # the study's exploit rules, 128x128) on the first 2,320
  [ -f "$DATA" ] || $XGX dataset make --split train --houses 520 --episodes-per-house 5 --out "$DATA"
  $XGX demos --expert frontier --expert-option exploit_rules=range --dataset "$DATA" \
    --camera 128 --episodes 2320 \
    --out-dir "$DEMOS" --jobs 2 --no-progress >"$OUT/demos.json"
}

il_one() {  # name stop_owner exploit_steps threads
  $XGX il --demos "$DEMOS" --run-dir "runs/il/v2_$1" --epochs 10 --threads "$4" \
    --stop-owner "$2" --exploit-steps "$3" --no-progress --resume >"$OUT/il_$1.json"
  cp "runs/il/v2_$1/curve.csv" "$OUT/il_${1}_curve.csv"
}

il() {
  # the paper's BC (every expert step a target: the common start of the RL runs), and BC with
  # no STOP in the explorer's head, keeping or dropping the expert's exploit-module steps;
  # two at a time (one thread each), the third with both threads
  il_one explorer explorer keep 1 &
  il_one exploit_keep exploit keep 1 &
  wait
  il_one exploit_drop exploit drop 2
}

ev() {  # name checkpoint options...: the 400 val episodes, with the exploit module (the study's
  # rules)
  ev_on val "$1" "$2" exploit=true exploit_rules=range "${@:3}"
}

ev_on() {  # split name checkpoint options...: the policy agent
  eval400 "$1" "$2" --agent policy --agent-option checkpoint="$3" "${@:4}"
}

ev_frontier() {  # split name rules options...: the frontier agent under the exploit
  # module's rules
  eval400 "$1" "$2" --agent frontier --agent-option exploit_rules="$3" "${@:4}"
}

eval400() {  # split name xgx-eval-options...: 400 episodes of val or test (the final table only)
  local split=$1 name=$2
  shift 2
  local data=$VAL dir=runs/eval/stop_owner_val400_$name json=$OUT/eval_$name.json
  if [ "$split" = test ]; then
    data=$TEST dir=runs/eval/stop_owner_test400_$name json=$OUT/test/eval_$name.json
  fi
  make_data
  mkdir -p "$OUT/test"
  if [ -z "${REDO:-}" ] && current "$json" "$data" "$@"; then
    echo "eval $name ($split): committed and current, skipped (REDO=1 redoes it)" >&2
    return 0
  fi
  $XGX eval "$@" --dataset "$data" --episodes 400 --camera 128 --jobs 2 --no-progress --resume \
    --out-dir "$dir" --json >"$json"
}

current() {  # json dataset xgx-eval-options...: the committed evaluation is whole (400 episodes)
  # and made from today's episode file and checkpoint: a fresh machine need not redo it
  [ -f "$1" ] || return 1
  local ckpt="" arg
  for arg in "${@:3}"; do
    case "$arg" in checkpoint=*) ckpt=${arg#checkpoint=} ;; esac
  done
  .venv/bin/python -c 'import json, sys
from xgx.utils.hashing import file_sha256
s = json.load(open(sys.argv[1]))
ok = s.get("episodes") == 400 and s.get("dataset_sha256") == file_sha256(sys.argv[2])
ok = ok and (not sys.argv[3] or s.get("checkpoint_sha256") == file_sha256(sys.argv[3]))
sys.exit(0 if ok else 1)' "$1" "$2" "$ckpt"
}

make_data() {  # the val and test episode sets, written once
  [ -f "$VAL" ] || $XGX dataset make --split val --houses 100 --episodes-per-house 4 --out "$VAL"
  [ -f "$TEST" ] || $XGX dataset make --split test --houses 100 --episodes-per-house 4 --out "$TEST"
}

export_il() {  # what load_policy needs, without the optimiser (xgx.agents.policy_agent)
  .venv/bin/python -c 'import sys; from xgx.agents.policy_agent import export_policy as e; e(*sys.argv[1:])' \
    runs/il/v2_explorer/latest.pt "$OUT/il_explorer.pt"
}

export_start() {  # the default start of `xgx train` (xgx.train.rl_config.IL_START): the same
  # weights, converted to stop_owner=exploit in the file (it records what it was trained with)
  .venv/bin/python -c 'import sys; from xgx.agents.policy_agent import export_policy as e; e(*sys.argv[1:], "exploit")' \
    "$OUT/il_explorer.pt" "$OUT/il_start_exploit.pt"
}

eval_il() {
  ev il_explorer runs/il/v2_explorer/latest.pt
  ev il_explorer_as_exploit runs/il/v2_explorer/latest.pt stop_owner=exploit convert_stop=true
  ev il_exploit_keep runs/il/v2_exploit_keep/latest.pt
  ev il_exploit_drop runs/il/v2_exploit_drop/latest.pt
}

# the screening runs at the old budget (384k frames), all from the paper-BC start: NAME ->
# mode stop_owner teacher_logprob
declare -A SCREEN=(
  [xgx_explorer_executed]="xgx explorer executed"
  [xgx_explorer_behaviour]="xgx explorer behaviour"
  [xgx_noteacherstop_executed]="xgx no_teacher_stop executed"
  [xgx_noteacherstop_behaviour]="xgx no_teacher_stop behaviour"
  [xgx_exploit_executed]="xgx exploit executed"
  [xgx_exploit_behaviour]="xgx exploit behaviour"
  [ppo_explorer]="ppo explorer executed"
  [xgx_exploit_behaviour_hofrontier]="xgx exploit behaviour frontier"
)

screen() {  # name: round 1 (configs/screen_stop_owner.yaml)
  read -r mode owner logprob <<<"${SCREEN[$1]}"
  OMP_NUM_THREADS=1 .venv/bin/torchrun --nproc_per_node=2 --master_port=29533 -m xgx.cli train \
    --config configs/screen_stop_owner.yaml --mode "$mode" --stop-owner "$owner" --convert-stop \
    --ppo.teacher-logprob "$logprob" --run-dir "runs/train/screen_$1" --no-progress --resume \
    >"$OUT/train_screen_$1.json"
  cp "runs/train/screen_$1/curve.csv" "$OUT/curve_screen_$1.csv"
}

screen2() {  # name: round 2, the fixed fine-tuning dynamics (configs/screen_stop_owner_v2.yaml)
  read -r mode owner logprob handover <<<"${SCREEN[$1]}"
  OMP_NUM_THREADS=1 .venv/bin/torchrun --nproc_per_node=2 --master_port=29533 -m xgx.cli train \
    --config configs/screen_stop_owner_v2.yaml --mode "$mode" --stop-owner "$owner" \
    --convert-stop --ppo.teacher-logprob "$logprob" --handover "${handover:-xgx}" \
    --run-dir "runs/train/screen2_$1" --no-progress --resume >"$OUT/train_screen2_$1.json"
  cp "runs/train/screen2_$1/curve.csv" "$OUT/curve_screen2_$1.csv"
}

eval_screen() {  # name: with the exploit module, under the run's own ownership
  ev "screen_$1" "runs/train/screen_$1/latest.pt"
}

eval_screen2() {  # name: with the hand-over the run trained with
  read -r _ _ _ handover <<<"${SCREEN[$1]}"
  ev "screen2_$1" "runs/train/screen2_$1/latest.pt" handover="${handover:-xgx}"
}

screen_all() {
  for name in xgx_exploit_behaviour xgx_explorer_executed xgx_exploit_executed xgx_explorer_behaviour xgx_noteacherstop_behaviour xgx_noteacherstop_executed ppo_explorer; do
    screen "$name"
    eval_screen "$name"
  done
}

screen2_all() {
  for name in xgx_exploit_behaviour xgx_exploit_executed ppo_explorer xgx_exploit_behaviour_hofrontier xgx_explorer_executed; do
    screen2 "$name"
    eval_screen2 "$name"
  done
}

# the scaled runs (item 3), all from the committed IL start: NAME -> mode stop_owner
# teacher_logprob seed. (a)/(b): PPO, evaluated without and with the exploit module; (c) XGX
# with STOP owned by the exploit module; (c') XGX as the paper has it
declare -A SCALE=(
  [xgx_exploit_behaviour_s0]="xgx exploit behaviour 0"
  [xgx_exploit_behaviour_s1]="xgx exploit behaviour 1"
  [xgx_explorer_executed_s0]="xgx explorer executed 0"
  [ppo_explorer_s0]="ppo explorer executed 0"
  [ppo_explorer_s1]="ppo explorer executed 1"
  # an extra, labelled row: (c) seed 0 paid its episodes' SPL instead of success (--reward spl,
  # a shaped reward, xgx.envs.objectnav.reward); not in the queue
  [xgx_exploit_behaviour_splreward_s0]="xgx exploit behaviour 0 spl"
)
# the extra run's pieces (`scale xgx_exploit_behaviour_splreward_s0 MINUTES`):
# -> $OUT/scale/xgx_exploit_behaviour_splreward_s0/{train.json,latest.pt,curve.csv,sessions.jsonl}
# and its evaluations (`eval-scale xgx_exploit_behaviour_splreward_s0 val|test clear_line`):
# -> $OUT/eval_scale_xgx_exploit_behaviour_splreward_s0_clear_line.json
# -> $OUT/test/eval_scale_xgx_exploit_behaviour_splreward_s0_clear_line.json

scale() {  # name minutes: one piece of at most `minutes`; the committed checkpoint is replaced
  if finished "$1"; then echo "scale $1: finished" >&2; return 0; fi
  read -r mode owner logprob seed reward <<<"${SCALE[$1]}"
  local resume=(--resume)
  mkdir -p "$OUT/scale/$1" "runs/train/scale_$1"
  if [ ! -f "runs/train/scale_$1/latest.pt" ] && [ -f "$OUT/scale/$1/latest.pt" ]; then
    resume=(--resume "$OUT/scale/$1/latest.pt")  # a fresh machine: the committed checkpoint
  fi
  OMP_NUM_THREADS=1 .venv/bin/torchrun --nproc_per_node=2 --master_port=29533 -m xgx.cli train \
    --config configs/scale_stop_owner.yaml --mode "$mode" --stop-owner "$owner" \
    --convert-stop --ppo.teacher-logprob "$logprob" --seed "$seed" --reward "${reward:-success}" \
    --run-dir "runs/train/scale_$1" --max-minutes "$2" --no-progress "${resume[@]}" \
    >"runs/train/scale_$1/train.json"  # copied when the piece ends: the committed one stays whole
  cp "runs/train/scale_$1/train.json" "$OUT/scale/$1/train.json"
  cp "runs/train/scale_$1/latest.pt" "$OUT/scale/$1/latest.pt"
  cp "runs/train/scale_$1/curve.csv" "$OUT/scale/$1/curve.csv"
  # one line per piece: how many sessions, frames and hours the row took
  .venv/bin/python benchmarks/log_piece.py "$OUT/scale/$1/train.json" "$OUT/scale/$1/sessions.jsonl"
}

finished() {  # name: the scaled run's committed summary says it is done
  grep -q '"finished": true' "$OUT/scale/$1/train.json" 2>/dev/null
}

queue() {  # minutes: the scaled runs in order within a time budget (a session), each one
  # continued until it is finished, then evaluated on the 400 val episodes (unless its
  # evaluation is committed: eval-scale redoes it); rerun to go on
  local end=$(($(date +%s) + $1 * 60)) left name
  for name in xgx_exploit_behaviour_s0 ppo_explorer_s0 xgx_explorer_executed_s0 xgx_exploit_behaviour_s1 ppo_explorer_s1; do
    left=$(((end - $(date +%s)) / 60))
    if [ "$left" -lt 10 ]; then break; fi
    if ! finished "$name"; then scale "$name" "$left"; fi
    # the val evaluation once: a fresh machine skips what is already committed
    if finished "$name" && [ ! -f "$OUT/eval_scale_$name.json" ]; then eval_scale "$name" val; fi
  done
}

scale_all() {  # minutes: a piece of each run
  for name in xgx_exploit_behaviour_s0 ppo_explorer_s0 xgx_explorer_executed_s0 xgx_exploit_behaviour_s1 ppo_explorer_s1; do
    scale "$name" "$1"
  done
}

eval_scale() {  # name split [rules]: rows (b), (c), (c') with the exploit module; for PPO also
  # (a); rules other than the study's (range) name the evaluations NAME_RULES
  local rules=${3:-range}
  if [ "$rules" != range ]; then
    ev_on "$2" "scale_${1}_$rules" "$OUT/scale/$1/latest.pt" exploit=true exploit_rules="$rules"
    return 0  # (a) has no exploit module: its rules are none
  fi
  ev_on "$2" "scale_$1" "$OUT/scale/$1/latest.pt" exploit=true exploit_rules=range
  if [ "${1%%_*}" = ppo ]; then
    ev_on "$2" "scale_${1}_noexploit" "$OUT/scale/$1/latest.pt" exploit=false
  fi
}

eval_scale_all() {  # split [rules]: every finished scaled run
  for name in xgx_exploit_behaviour_s0 ppo_explorer_s0 xgx_explorer_executed_s0 xgx_exploit_behaviour_s1 ppo_explorer_s1; do
    if grep -q '"finished": true' "$OUT/scale/$name/train.json" 2>/dev/null; then
      eval_scale "$name" "$1" "${2:-range}"
    fi
  done
}

refs() {  # split [rules]: the RL start and frontier (both hand-overs), Table 2's references
  local rules=${2:-range} suffix=""
  if [ "$rules" != range ]; then
    suffix="_$rules"
  fi
  ev_on "$1" "il_explorer_as_exploit_handover_frontier$suffix" "$OUT/il_explorer.pt" exploit=true \
    stop_owner=exploit convert_stop=true handover=frontier exploit_rules="$rules"
  ev_frontier "$1" "frontier$suffix" "$rules"
  ev_frontier "$1" "frontier_handover_xgx$suffix" "$rules" handover=xgx
}

test_refs() {  # the references on the test episodes
  refs test
}

clear_line() {  # split: Table 2 again with the exploit module's clear-line STOP rule
  # (exploit_rules=clear_line, benchmarks/clear_line.sh): the references, then every finished run
  refs "$1" clear_line
  eval_scale_all "$1" clear_line
}

final_test() {  # [name]: Table 2 on the 400 test episodes (the final table only, never a
  # choice): the exploit module's defaults (clear_line) for every row that has one, and row (a),
  # which has none; with a name, only that finished run's rows
  local names=(ppo_explorer_s0 ppo_explorer_s1)
  if [ -n "${1:-}" ]; then
    finished "$1" || { echo "final-test $1: not finished" >&2; return 1; }
    eval_scale "$1" test clear_line
    names=("$1")
  else
    clear_line test
  fi
  for name in "${names[@]}"; do
    [ "${name%%_*}" = ppo ] || continue
    if finished "$name" && [ ! -f "$OUT/test/eval_scale_${name}_noexploit.json" ]; then
      ev_on test "scale_${name}_noexploit" "$OUT/scale/$name/latest.pt" exploit=false
    fi
  done
}

greedy() {  # (c) seed 0 with the explorer's argmax action instead of a sample, the exploit
  # module's default rules, on val: an inference choice (SPL), so val only
  ev_on val scale_xgx_exploit_behaviour_s0_clear_line_greedy \
    "$OUT/scale/xgx_exploit_behaviour_s0/latest.pt" exploit=true exploit_rules=clear_line \
    deterministic=true
}

handover() {
  # XGX, trained with the paper's hand-over, run with the frontier expert's (goal range <= 5 m)
  ev screen2_xgx_exploit_behaviour_handover_frontier \
    runs/train/screen2_xgx_exploit_behaviour/latest.pt handover=frontier
  # the RL start (converted to stop_owner=exploit) with the frontier expert's hand-over
  ev il_explorer_as_exploit_handover_frontier runs/il/v2_explorer/latest.pt stop_owner=exploit \
    convert_stop=true handover=frontier
  # frontier with XGX's hand-over (goal z-depth <= 2.5 m, the module's default map)
  ev_frontier val frontier_handover_xgx range handover=xgx
}

analysis() {
  # the reference: frontier (its own switch, the study's rules, 128x128)
  ev_frontier val frontier range
  # the RL start, converted to stop_owner=exploit, again: the first evaluation predates the facts
  ev il_start_facts runs/il/v2_explorer/latest.pt stop_owner=exploit convert_stop=true
  local dirs=(runs/eval/stop_owner_val400_frontier runs/eval/stop_owner_val400_il_start_facts)
  local names=(frontier il_start)
  for name in il_explorer_as_exploit_handover_frontier screen2_xgx_exploit_behaviour screen2_xgx_exploit_executed scale_xgx_exploit_behaviour_s0 scale_xgx_exploit_behaviour_s1 scale_xgx_explorer_executed_s0 scale_ppo_explorer_s0 scale_ppo_explorer_s0_noexploit; do
    if [ -f "runs/eval/stop_owner_val400_$name/summary.json" ]; then
      dirs+=("runs/eval/stop_owner_val400_$name")
      names+=("$name")
    fi
  done
  .venv/bin/python benchmarks/explorer_analysis.py "${dirs[@]}" --names "${names[@]}" \
    --out results/objectnav/explorer_analysis >/dev/null
}

case "${1:-}" in
  demos) demos ;;
  il) il ;;
  eval-il) eval_il ;;
  export-il) export_il ;;
  export-start) export_start ;;
  screen) screen "$2"; eval_screen "$2" ;;
  screen-all) screen_all ;;
  eval-screen) eval_screen "$2" ;;
  screen2) screen2 "$2"; eval_screen2 "$2" ;;
  screen2-all) screen2_all ;;
  scale) scale "$2" "$3" ;;
  scale-all) scale_all "$2" ;;
  queue) queue "$2" ;;
  eval-scale) eval_scale "$2" "${3:-val}" "${4:-range}" ;;
  eval-scale-all) eval_scale_all "${2:-val}" "${3:-range}" ;;
  test-refs) test_refs ;;
  clear-line) clear_line "${2:-val}" ;;
  final-test) final_test "${2:-}" ;;
  analysis) analysis ;;
  handover) handover ;;
  greedy) greedy ;;
  report) .venv/bin/python benchmarks/stop_owner_report.py "$OUT" ;;  # -> $OUT/table.md, $OUT/table.json, $OUT/curves.png
  *) sed -n 2,46p "$0"; exit 2 ;;
esac
