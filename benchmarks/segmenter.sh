#!/usr/bin/env bash
# The commands behind every number in results/objectnav/segmenter.json (run from the repo root).
# The last-mile comparisons use the exploit module's paper rules, as when they were measured.
# CPU only, one torch thread; check `uptime` first: the machine is shared. Training took about
# 20 minutes of wall time here (2 shared cores), the evaluation about as long.
set -euo pipefail
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
RUN=runs/segmenter/rednet_lite_128
# 4000 frames from training houses 0-99 (128x128), 2200 steps of batch 16; --resume "$RUN"
# continues an interrupted run from its latest.pt
$XGX segmenter train --frames.houses 100 --frames.frames-per-house 40 --optim.steps 2200 \
  --max-minutes 24 --run-dir "$RUN"
.venv/bin/python -c "from xgx.perception.segmenter import export_model as e; \
  e('$RUN/latest.pt', 'results/objectnav/segmenter_rednet_lite_128.pt')"
# 600 frames of validation houses 1000000-1000049 + 200 last-mile episodes of the same houses,
# each run with ground-truth and with learned semantics (camera 128x128, the training resolution)
$XGX segmenter eval --checkpoint results/objectnav/segmenter_rednet_lite_128.pt \
  --lastmile-episodes 200 --lastmile-houses 50 --exploit-rules paper --no-progress \
  --out results/objectnav/segmenter.json --examples-png results/objectnav/segmenter_examples.png
# each --out X.json also writes X_lastmile_episodes.jsonl.gz, the last-mile episodes' records:
# results/objectnav/segmenter_lastmile_episodes.jsonl.gz here, the ones named in the loops below
# the same checkpoint and episodes with stricter masks: confidence threshold 0.7 / 0.9, and
# predicted regions under 32 pixels dropped (the phase switch and the exploit module unchanged)
for t in 0.7 0.9; do
  $XGX segmenter eval --checkpoint results/objectnav/segmenter_rednet_lite_128.pt --threshold $t \
    --lastmile-episodes 200 --lastmile-houses 50 --exploit-rules paper --no-progress --examples 0 \
    --out results/objectnav/segmenter_threshold$t.json
  # + results/objectnav/segmenter_threshold${t}_lastmile_episodes.jsonl.gz
done
for t in 0.5 0.9; do
  $XGX segmenter eval --checkpoint results/objectnav/segmenter_rednet_lite_128.pt --threshold $t \
    --min-component-pixels 32 --lastmile-episodes 200 --lastmile-houses 50 --exploit-rules paper --no-progress \
    --examples 0 --out results/objectnav/segmenter_threshold${t}_min32.json
  # + results/objectnav/segmenter_threshold${t}_min32_lastmile_episodes.jsonl.gz
done
