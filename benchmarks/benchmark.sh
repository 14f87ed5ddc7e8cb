#!/usr/bin/env bash
# Issue 8: every number in results/objectnav/benchmark/ (tables, bars.png, failures.png, replays/).
# Resumable: trainings continue from their checkpoints, finished stages and evaluations are
# skipped (the fine-tuning evaluations are shared with benchmarks/finetune.sh). From scratch on
# 2 CPU cores this is about 8 hours (demonstrations 32 min, IL 16 min, three RL runs of 384k
# frames at ~100 steps/s each, 9 evaluations of 400 episodes).
# Outputs of `xgx benchmark objectnav` (src/xgx/bench/benchmark/):
#   results/objectnav/benchmark/{benchmark.md,benchmark.json,bars.png,failures.png}
#   results/objectnav/benchmark/eval_{rl_scratch,frontier,il_rl_decomp_seg,xgx_seg}.json (the rows
#   not shared with benchmarks/finetune.sh), and replays named from the XGX evaluation (its first
#   success, then the first failure of each class, most frequent first; an MP4 of the second):
#   results/objectnav/benchmark/replays/xgx_{0_success.png,2_goal_never_seen.png}
#   results/objectnav/benchmark/replays/xgx_1_stopped_at_wrong_object.{png,mp4}
set -euo pipefail
export MUJOCO_GL=egl
.venv/bin/xgx benchmark objectnav "$@"
# the two learned-segmenter rows at the segmenter's default masks (confidence 0.5, no region
# filter), which the benchmark measured before it took the strictest ones (README.md there)
T05=results/objectnav/benchmark/threshold0.5
mkdir -p "$T05"
seg05() {  # row checkpoint
  [ -s "$T05/eval_$1.json" ] && return 0
  .venv/bin/xgx eval --agent policy --agent-option checkpoint="$2" exploit=true exploit_rules=paper \
    segmenter=results/objectnav/segmenter_rednet_lite_128.pt --dataset data/objectnav/val_g6_100x4.json.gz \
    --episodes 400 --camera 128 --no-progress --overwrite --out-dir "runs/eval/bench_$1_threshold0.5" --json --trace \
    > "$T05/eval_$1.json.tmp"
  mv "$T05/eval_$1.json.tmp" "$T05/eval_$1.json"
}
seg05 il_rl_decomp_seg runs/train/ppo/latest.pt
seg05 xgx_seg runs/train/xgx/latest.pt
