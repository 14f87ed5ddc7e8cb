#!/usr/bin/env bash
# The commands behind every ObjectNav number in results/objectnav/ (run from the repo root).
# Check `uptime` first: the benchmark shares the cores with anything else running.
set -euo pipefail
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
$XGX dataset make --split val
$XGX eval --agent shortest_path --split val --episodes 200 --json --no-progress \
  --overwrite --out-dir runs/eval/shortest_path_val200
cp runs/eval/shortest_path_val200/summary.json results/objectnav/eval_shortest_path_val200.json
gzip -c runs/eval/shortest_path_val200/episodes.jsonl > results/objectnav/eval_shortest_path_val200_episodes.jsonl.gz
$XGX bench env --all --steps 2000 --houses 20 --json --out results/objectnav/bench_env.json
for ep in 0 12 40; do
  # with --gallery also results/objectnav/frames/val_episode_${ep}_gallery.png
  $XGX objectnav view --split val --episode "$ep" --gallery --out "results/objectnav/frames/val_episode_$ep.png"
done
