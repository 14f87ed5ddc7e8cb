#!/usr/bin/env bash
# Issue 18: the learned segmenter's operating point at the paper's 640x480 camera. The point
# was chosen at 128x128, where the segmenter's input is the frame; at 640x480 the network still
# sees 128x128 and its labels are resized back, so a mask's outline is wrong by ~5 frame pixels
# per segmenter pixel. The shipped agent on the 400 val episodes at 640x480:
#   benchmarks/segmenter_camera.sh eval    # the learned segmenter with the mask eroded by 3
#                                          # frame pixels (the recorded 3 read as frame pixels:
#                                          # what ran before) and by 15 (the recorded 3 pixels of
#                                          # the segmenter's input, scaled by 640 / 128), then
#                                          # ground-truth semantics (~22 min each on 2 cores)
#   benchmarks/segmenter_camera.sh check   # the default (no erosion option: the agent scales
#                                          # the recorded point) on the first 40 of them, to
#                                          # compare with the explicit 15, and at 128x128 with
#                                          # the 128x128 records of before (~4 min)
#   benchmarks/segmenter_camera.sh robot   # the robot's exploit module (the Navigator's: 1 px
#                                          # of erosion, wider chords) with the segmenter, and
#                                          # with the scaled 15 px instead (~22 min each)
#   benchmarks/segmenter_camera.sh cameras # the segmenter taught the 4:3 camera too
#                                          # (benchmarks/segmenter.sh cameras) at SEG's point,
#                                          # at 640x480 and at 128x128 (~20 + 8 min)
#   benchmarks/segmenter_camera.sh strict  # the shipped segmenter with stricter evidence
#                                          # (4 frames at 0.97) at 640x480 (~20 min)
#   benchmarks/segmenter_camera.sh report  # table.json (benchmarks/segmenter_camera_report.py)
# Writes results/objectnav/segmenter_camera/. An evaluation whose summary exists is kept
# (--resume: rerun after `rm -r runs/eval/segmenter_camera_*`). CPU only; check `uptime` first.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
OUT=results/objectnav/segmenter_camera
VAL=data/objectnav/val_g6_100x4.json.gz
AGENT=results/objectnav/xgx_cpu.pt
SEG=results/objectnav/segmenter_rednet_lite_128.pt
mkdir -p "$OUT"

ev() {  # name episodes camera [agent options...]
  local name=$1
  local episodes=$2
  local camera=$3
  local run=runs/eval/segmenter_camera_${name}
  shift 3
  [ -f "$VAL" ] || $XGX dataset make --split val --houses 100 --episodes-per-house 4 --out "$VAL"
  if [ ! -s "$run/summary.json" ]; then
    $XGX eval --agent policy --agent-option checkpoint="$AGENT" "$@" \
      --dataset "$VAL" --episodes "$episodes" --jobs 2 --camera "$camera" \
      --no-progress --resume --out-dir "$run" --json --trace >/dev/null
  fi
  cp "$run/summary.json" "$OUT/${name}.json"
  gzip -nc "$run/episodes.jsonl" >"$OUT/${name}_episodes.jsonl.gz"
}

evals() {
  ev seg_erode3 400 640x480 segmenter="$SEG" goal_erode_px=3
  ev seg_erode15 400 640x480 segmenter="$SEG" goal_erode_px=15
  ev gt 400 640x480
}

checks() {
  # the default at 640x480 (the agent scales the point: 15 px) against the explicit 15, and at
  # the point's own 128x128 (3 px, as before) against results/objectnav/policy_runtime/'s run
  ev seg_default_check 40 640x480 segmenter="$SEG"
  ev seg_128_check 40 128 segmenter="$SEG"
}

robot() {
  # the robot's exploit module (xgx.runtime.navigator.ROBOT_MODULE: goal_erode_px=1,
  # axes_chord_samples=8, as the Navigator and xgx serve build it) with the learned segmenter,
  # and the same with the point's erosion scaled to the frame instead of the 1 px
  ev seg_robot 400 640x480 segmenter="$SEG" goal_erode_px=1 axes_chord_samples=8
  ev seg_robot_erode15 400 640x480 segmenter="$SEG" goal_erode_px=15 axes_chord_samples=8
}

cameras() {
  # the network taught the 4:3 camera too (benchmarks/segmenter.sh cameras, cameras-eval) at
  # SEG's operating point, every setting explicit (the candidate's file records no point: none
  # was chosen for it): at 640x480 with the point's erosion scaled to the frame (15 px), and at
  # 128x128 with its 3 px, against seg_erode15 here and ../policy_runtime/seg_onnxruntime
  local cand=results/objectnav/segmenter_cameras/candidate.pt
  local point=(threshold=0.5 min_component_pixels=0 goal_evidence=true confirm_frames=3
    confirm_probability=0.8 verify_steps=0)
  ev cameras_seg 400 640x480 segmenter="$cand" "${point[@]}" goal_erode_px=15
  ev cameras_seg_128 400 128 segmenter="$cand" "${point[@]}" goal_erode_px=3
}

strict() {
  # the shipped segmenter at 640x480 with stricter goal evidence than its point (4 frames at
  # 0.97, the strictest of the sweep's grid; the point's 3 frames at 0.8 were chosen at
  # 128x128): do the wrong-object stops at this camera yield to confirmation? At the 5 m
  # hand-over of seg_erode15, its comparison (the shipped agent records 7 m since a155bed)
  ev seg_strict 400 640x480 segmenter="$SEG" confirm_frames=4 confirm_probability=0.97 \
    handover=frontier delta_m=5.0
}

case "${1:-}" in
  eval) evals ;;
  check) checks ;;
  robot) robot ;;
  cameras) cameras ;;
  strict) strict ;;
  report) .venv/bin/python benchmarks/segmenter_camera_report.py "$OUT" >/dev/null ;;  # -> results/objectnav/segmenter_camera/table.json
  *) sed -n 2,25p "$0"; exit 2 ;;
esac
