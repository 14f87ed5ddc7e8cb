#!/usr/bin/env bash
# The shipped XGX agent's inference choices (issue 21: its SPL against frontier's), from the repo
# root on 2 CPU cores. Every evaluation: the 400 episodes of val (choices) or test (the final
# table only, never a choice), 128x128, ground-truth semantics unless a name says seg, the
# exploit module's default rules, `--jobs 2`, ~3 min each. Results: results/objectnav/inference/
# (NAME.json, the summary; NAME_episodes.jsonl.gz, the per-episode records for paired
# differences), table.json / table.md from benchmarks/inference_report.py.
#   benchmarks/inference.sh choices        # (c) seed 0 (the shipped agent) on val under each
#                                          # choice: sampling temperature, unstick, hand-over
#                                          # distance (~25 min)
#   benchmarks/inference.sh chosen [val|test]  # the chosen hand-over distance ($CHOSEN) and the
#                                          # preset's, for (c) seeds 0 and 1, the RL start and
#                                          # frontier; on val also the learned segmenter (~30 min)
#   benchmarks/inference.sh spl [val|test] # the extra, shaped-reward run ((c) seed 0 paid its
#                                          # episodes' SPL, stop_owner.sh scale
#                                          # xgx_exploit_behaviour_splreward_s0) at both distances
#   benchmarks/inference.sh spl-analysis   # where its SPL goes on val against (c) seed 0 and
#                                          # frontier, at 7 m (benchmarks/explorer_analysis.py)
#   benchmarks/inference.sh room-prior     # a bound on what room priors could add: frontier
#                                          # choosing its frontier by P(goal category | room
#                                          # kind), knowing every room's kind (oracle) or only
#                                          # those it has seen (seen), and the same code with no
#                                          # prior (nearest); on val (~25 min)
#   benchmarks/inference.sh object-prior   # frontier steered by the goal categories it has
#                                          # seen (xgx.agents.object_prior, not privileged); on
#                                          # val at 5 and 7 m (~12 min)
#   benchmarks/inference.sh stale          # frontier and the object-prior frontier with
#                                          # stale_steps=20 (frontiers near the agent for 20
#                                          # steps are dropped); on val (~10 min)
#   benchmarks/inference.sh check          # the shipped agent's default (its recorded distance)
#                                          # on 40 val episodes (~20 s)
#   benchmarks/inference.sh report         # table.json, table.md
# An evaluation whose summary exists is kept (--resume; rerun after `rm -r runs/eval/inference_*`).
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
OUT=results/objectnav/inference
VAL=data/objectnav/val_g6_100x4.json.gz  # the 400 val episodes of every ObjectNav table
TEST=data/objectnav/test_g6_100x4.json.gz  # 400 test-split episodes: the final table only
SHIPPED=results/objectnav/xgx_cpu.pt  # (c) seed 0's export
SEED1=results/objectnav/stop_owner/scale/xgx_exploit_behaviour_s1/latest.pt
SPLRUN=results/objectnav/stop_owner/scale/xgx_exploit_behaviour_splreward_s0/latest.pt
IL=results/objectnav/stop_owner/il_explorer.pt  # the RL start (converted below, as Table 2 runs it)
SEG=results/objectnav/segmenter_rednet_lite_128.pt
PRESET=5.0  # the frontier hand-over preset's distance (goal range, m), which the RL runs trained
# with; every row names its distance, so that a row means the same whatever the agent's default
CHOSEN=7.0  # the hand-over distance chosen on val (`choices`; the rows named delta7)
mkdir -p "$OUT"

ev() {  # split name agent-and-options...: 400 episodes (EPISODES=N: fewer)
  local split=$1 name=$2 data=$VAL
  shift 2
  [ "$split" = test ] && data=$TEST
  [ -f "$VAL" ] || $XGX dataset make --split val --houses 100 --episodes-per-house 4 --out "$VAL"
  [ -f "$TEST" ] || $XGX dataset make --split test --houses 100 --episodes-per-house 4 --out "$TEST"
  local run=runs/eval/inference_${split}_$name
  if [ ! -s "$run/summary.json" ]; then
    $XGX eval "$@" --dataset "$data" --episodes "${EPISODES:-400}" --camera 128 --jobs 2 --no-progress \
      --resume --out-dir "$run" --json >/dev/null
  fi
  cp "$run/summary.json" "$OUT/${split}_${name}.json"
  gzip -nc "$run/episodes.jsonl" >"$OUT/${split}_${name}_episodes.jsonl.gz"
}

policy() {  # split name checkpoint options...: the policy agent (with the exploit module)
  ev "$1" "$2" --agent policy --agent-option checkpoint="$3" "${@:4}"
}

choices() {
  local at=(handover=frontier delta_m="$PRESET")
  policy val s0 "$SHIPPED" "${at[@]}"
  policy val s0_temp0.5 "$SHIPPED" "${at[@]}" temperature=0.5
  policy val s0_temp0.7 "$SHIPPED" "${at[@]}" temperature=0.7
  policy val s0_unstick "$SHIPPED" "${at[@]}" unstick_m=0.1
  policy val s0_unstick_temp0.5 "$SHIPPED" "${at[@]}" unstick_m=0.1 temperature=0.5
  policy val s0_delta7 "$SHIPPED" handover=frontier delta_m=7.0
  policy val s0_delta9 "$SHIPPED" handover=frontier delta_m=9.0
}

chosen() {  # split: each agent at the preset's distance and at the chosen one
  # -> $OUT/{val,test}_{s0,s1,il_start,frontier}{,_delta7}{.json,_episodes.jsonl.gz},
  #    $OUT/val_seg_s0{,_delta7}{.json,_episodes.jsonl.gz}
  local at=(handover=frontier delta_m="$PRESET") to=(handover=frontier delta_m="$CHOSEN")
  local convert=(exploit=true stop_owner=exploit convert_stop=true)
  policy "$1" s0 "$SHIPPED" "${at[@]}"
  policy "$1" s1 "$SEED1" "${at[@]}"
  policy "$1" il_start "$IL" "${convert[@]}" "${at[@]}"
  ev "$1" frontier --agent frontier --agent-option "${at[@]}"
  policy "$1" s0_delta7 "$SHIPPED" "${to[@]}"
  policy "$1" s1_delta7 "$SEED1" "${to[@]}"
  policy "$1" il_start_delta7 "$IL" "${convert[@]}" "${to[@]}"
  ev "$1" frontier_delta7 --agent frontier --agent-option "${to[@]}"
  if [ "$1" = val ]; then  # the learned segmenter at its recorded operating point
    policy val seg_s0 "$SHIPPED" segmenter="$SEG" "${at[@]}"
    policy val seg_s0_delta7 "$SHIPPED" segmenter="$SEG" "${to[@]}"
  fi
}

spl() {  # split: the shaped-reward run (a labelled extra row) at the preset's distance and the
  # chosen one, paired with (c) seed 0 and frontier in the report
  # -> $OUT/{val,test}_spl_s0{,_delta7}{.json,_episodes.jsonl.gz}
  policy "$1" spl_s0 "$SPLRUN" handover=frontier delta_m="$PRESET"
  policy "$1" spl_s0_delta7 "$SPLRUN" handover=frontier delta_m="$CHOSEN"
}

spl_analysis() {  # the val evaluations at 7 m of frontier, (c) seed 0 and the shaped-reward run
  # (after `chosen val` and `spl val`), by benchmarks/explorer_analysis.py
  # -> $OUT/spl_analysis/analysis.json, $OUT/spl_analysis/analysis.md, $OUT/spl_analysis/analysis.png
  .venv/bin/python benchmarks/explorer_analysis.py runs/eval/inference_val_frontier_delta7 \
    runs/eval/inference_val_s0_delta7 runs/eval/inference_val_spl_s0_delta7 \
    --names frontier s0 spl_s0 --out "$OUT/spl_analysis" >/dev/null
}

room_prior() {  # the privileged room-prior frontier (xgx.agents.room_prior) on val
  # -> $OUT/val_frontier_prior_{oracle,seen,nearest,oracle_delta7}{.json,_episodes.jsonl.gz}
  local at=(handover=frontier delta_m="$PRESET")
  ev val frontier_prior_oracle --agent frontier_room_prior --agent-option "${at[@]}" rooms=oracle
  ev val frontier_prior_seen --agent frontier_room_prior --agent-option "${at[@]}" rooms=seen
  ev val frontier_prior_nearest --agent frontier_room_prior --agent-option "${at[@]}" weight_m=0
  ev val frontier_prior_oracle_delta7 --agent frontier_room_prior \
    --agent-option handover=frontier delta_m="$CHOSEN" rooms=oracle
}

object_prior() {  # the object-prior frontier (xgx.agents.object_prior) on val
  # -> $OUT/val_frontier_object_prior{,_delta7}{.json,_episodes.jsonl.gz}
  ev val frontier_object_prior --agent frontier_object_prior \
    --agent-option handover=frontier delta_m="$PRESET"
  ev val frontier_object_prior_delta7 --agent frontier_object_prior \
    --agent-option handover=frontier delta_m="$CHOSEN"
}

stale() {  # frontier dropping the frontiers it stays near unresolved (FrontierConfig.stale_steps)
  # -> $OUT/val_frontier_stale20{.json,_episodes.jsonl.gz}
  ev val frontier_stale20 --agent frontier --agent-option handover=frontier delta_m="$PRESET" \
    stale_steps=20
  # -> $OUT/val_frontier_object_prior_stale20{.json,_episodes.jsonl.gz}
  ev val frontier_object_prior_stale20 --agent frontier_object_prior \
    --agent-option handover=frontier delta_m="$PRESET" stale_steps=20
}

check() {  # the shipped agent with no hand-over option (its recorded distance) on 40 val
  # episodes, to compare with val_s0_delta7 (report: default_check)
  # -> $OUT/val_default_check{.json,_episodes.jsonl.gz}
  EPISODES=40 policy val default_check "$SHIPPED"
}

case "${1:-}" in
  choices) choices ;;
  check) check ;;
  chosen) chosen "${2:-val}" ;;
  spl) spl "${2:-val}" ;;
  spl-analysis) spl_analysis ;;
  room-prior) room_prior ;;
  object-prior) object_prior ;;
  stale) stale ;;
  report) .venv/bin/python benchmarks/inference_report.py "$OUT" ;;  # -> $OUT/table.json, $OUT/table.md
  *) sed -n 2,32p "$0"; exit 2 ;;
esac
