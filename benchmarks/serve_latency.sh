#!/usr/bin/env bash
# Issue 19: per-step latency of `xgx serve` at 640x480 with the shipped agent on one core
# (torch threads 1, the server pinned to core 0): ground-truth masks and the learned segmenter,
# 500 timed steps each, from the robot's side (request to reply) and inside the server.
# benchmarks/serve_latency.py does the work; extra arguments go to it (e.g. --steps 20).
# Writes results/objectnav/serve_latency.json (OUT=... elsewhere). A few minutes; run it on an
# idle machine (check `uptime`: the numbers are this machine's at that moment).
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl LP_NUM_THREADS=1
OUT=${OUT:-results/objectnav/serve_latency.json}
.venv/bin/python benchmarks/serve_latency.py --out "$OUT" "$@"
echo "wrote $OUT"
