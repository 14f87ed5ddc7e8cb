#!/usr/bin/env bash
# Issues 8 and 21: every number in results/objectnav/benchmark/ (tables, bars.png, failures.png,
# replays/). Resumable: trainings continue from their checkpoints, finished stages and
# evaluations are skipped. Two row sets (src/xgx/bench/benchmark/stages.py):
# - main rows (Tables 1-3): the agents of the STOP-ownership study with the exploit module's
#   default rules by name (exploit_rules=clear_line; the study's runs trained with the rules
#   before them, 'range') and each agent's default hand-over. Their scaled runs
#   (1.536M RL frames) are trained in pieces by `benchmarks/stop_owner.sh scale NAME MINUTES`, not
#   here; the benchmark evaluates a committed checkpoint only once its train.json says
#   "finished": true (else the row is reported missing, with the frames done):
#   results/objectnav/stop_owner/scale/ppo_explorer_s0/{latest.pt,train.json} ((a), (b)),
#   results/objectnav/stop_owner/scale/xgx_exploit_behaviour_s0/{latest.pt,train.json} ((c)),
#   results/objectnav/stop_owner/scale/xgx_explorer_executed_s0/{latest.pt,train.json} ((c')),
#   from the IL start results/objectnav/stop_owner/il_explorer.pt (its demonstrations:
#   results/objectnav/stop_owner/il_explorer.json);
# - earlier rows (their own table): the paper's exploit rules (exploit_rules=paper), STOP owned
#   by the explorer, the three RL runs of 384k frames this command trains. From scratch on 2 CPU
#   cores these are about 8 hours (demonstrations 32 min, IL 16 min, three RL runs at ~100
#   steps/s each, 9 evaluations of 400 episodes).
# Outputs of `xgx benchmark objectnav` (src/xgx/bench/benchmark/):
#   results/objectnav/benchmark/{benchmark.md,benchmark.json,bars.png,failures.png}
#   results/objectnav/benchmark/eval_{rl_scratch,frontier,il_rl_decomp_seg,xgx_seg}.json (the
#   earlier rows not shared with benchmarks/finetune.sh),
#   results/objectnav/benchmark/eval_{scale_b_seg,scale_c_seg}.json (the scaled runs (b) and (c)
#   with the learned segmenter), and replays named from the earlier XGX evaluation (its first
#   success, then the first failure of each class, most frequent first; an MP4 of the second):
#   results/objectnav/benchmark/replays/xgx_{0_success.png,2_goal_never_seen.png}
#   results/objectnav/benchmark/replays/xgx_1_stopped_at_wrong_object.{png,mp4}
# Shared rows, evaluated here only when missing (the agent, options and episodes of the script
# named):
#   results/objectnav/finetune/eval_{il_alone,a_ppo,il_exploit,b_ppo_exploit,c_xgx}.json
#   (benchmarks/finetune.sh); results/objectnav/stop_owner/eval_frontier_clear_line.json and
#   results/objectnav/stop_owner/eval_il_explorer_as_exploit_handover_frontier_clear_line.json
#   (benchmarks/stop_owner.sh clear-line val),
#   results/objectnav/stop_owner/eval_scale_ppo_explorer_s0_noexploit.json (row (a),
#   benchmarks/stop_owner.sh eval-scale NAME),
#   results/objectnav/stop_owner/eval_scale_ppo_explorer_s0_clear_line.json (b),
#   results/objectnav/stop_owner/eval_scale_xgx_exploit_behaviour_s0_clear_line.json (c),
#   results/objectnav/stop_owner/eval_scale_xgx_explorer_executed_s0_clear_line.json (c')
#   (benchmarks/stop_owner.sh clear-line val).
# After the benchmark: the two earlier learned-segmenter rows at the first segmenter's default
# masks (results/objectnav/segmenter_rednet_lite_128_v1.pt, the default when they were made):
#   results/objectnav/benchmark/threshold0.5/eval_{il_rl_decomp_seg,xgx_seg}.json
set -euo pipefail
export MUJOCO_GL=egl
.venv/bin/xgx benchmark objectnav "$@"
# the two learned-segmenter rows at the segmenter's default masks (confidence 0.5, no region
# filter), which the benchmark measured before it took the strictest ones (README.md there), and
# before goal evidence existed: the settings of then, spelled out (a segmenter checkpoint with an
# operating point would otherwise give its own)
T05=results/objectnav/benchmark/threshold0.5
mkdir -p "$T05"
seg05() {  # row checkpoint
  [ -s "$T05/eval_$1.json" ] && return 0
  .venv/bin/xgx eval --agent policy --agent-option checkpoint="$2" exploit=true exploit_rules=paper \
    segmenter=results/objectnav/segmenter_rednet_lite_128_v1.pt threshold=0.5 min_component_pixels=0 goal_evidence=false \
    --dataset data/objectnav/val_g6_100x4.json.gz \
    --episodes 400 --camera 128 --no-progress --overwrite --out-dir "runs/eval/bench_$1_threshold0.5" --json --trace \
    > "$T05/eval_$1.json.tmp"
  mv "$T05/eval_$1.json.tmp" "$T05/eval_$1.json"
}
seg05 il_rl_decomp_seg runs/train/ppo/latest.pt
seg05 xgx_seg runs/train/xgx/latest.pt
