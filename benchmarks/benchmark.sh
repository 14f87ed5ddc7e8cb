#!/usr/bin/env bash
# Issue 8: every number in results/objectnav/benchmark/ (tables, bars.png, failures.png, replays/).
# Resumable: trainings continue from their checkpoints, finished stages and evaluations are
# skipped (the fine-tuning evaluations are shared with benchmarks/finetune.sh). From scratch on
# 2 CPU cores this is about 8 hours (demonstrations 32 min, IL 16 min, three RL runs of 384k
# frames at ~100 steps/s each, 9 evaluations of 400 episodes).
set -euo pipefail
export MUJOCO_GL=egl
.venv/bin/xgx benchmark objectnav "$@"
