#!/usr/bin/env bash
# The commands behind every number in results/objectnav/segmenter*.json (run from the repo root).
#   benchmarks/segmenter.sh [first]      # the first segmenter (SEG_V1): train, evaluate, thresholds
#   benchmarks/segmenter.sh recipe MINUTES  # the agent-view recipe (issue 18): one piece of at
#                                        # most MINUTES of training, resumed on every call; once
#                                        # the run is finished, its export and evaluation
#                                        # (THREADS=2: the piece's torch threads, default 1)
#   benchmarks/segmenter.sh recipe-eval  # (again) the finished run's export, calibration, evaluation
#   benchmarks/segmenter.sh long MINUTES # the recipe's longer schedule, a piece per call
#   benchmarks/segmenter.sh cameras MINUTES  # SEG taught the 4:3 camera too, a piece per call
#   benchmarks/segmenter.sh cameras-eval # its network against SEG's at 128x128 and 640x480
#   benchmarks/segmenter.sh candidates   # both finished runs calibrated, scored on val frames
#   benchmarks/segmenter.sh adopt NAME   # NAME (recipe | long) becomes SEG: export, calibrate,
#                                        # evaluate (then operating-point, lastmile)
#   benchmarks/segmenter.sh evaluate     # (again) SEG's evaluation: segmenter.json, PNGs
#   benchmarks/segmenter.sh speed        # per-frame inference time of both networks, one core
#   benchmarks/segmenter.sh operating-point  # choose SEG's operating point on whole episodes of
#                                        # training houses and record it in SEG (issue 18 item 3)
#   benchmarks/segmenter.sh lastmile     # the last mile with ground-truth vs SEG's masks: 500 val
#                                        # starts, the exploit module's defaults, SEG's point
#                                        # without its nearer look, then each goal_erode_px 0-3
#                                        # (~1-2 min each with 2 jobs); who stopped per failure
#   benchmarks/segmenter.sh lastmile-looks  # the same starts with SEG's point and a nearer look
#   benchmarks/segmenter.sh look-check   # the look on 300 more training-house episodes (~15 min)
#   benchmarks/segmenter.sh runtime-check  # onnxruntime against torchscript, per episode (~15 min)
# CPU only, one torch thread unless THREADS says more; check `uptime` first: the machine is shared.
set -euo pipefail
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
OUT=results/objectnav
SEG=results/objectnav/segmenter_rednet_lite_128.pt  # the checkpoint the agents load by default
# the first segmenter, the default until the agent-view recipe's export replaced it: every
# result measured with it names this file (the same bytes as SEG at 83370d2 and before)
SEG_V1=results/objectnav/segmenter_rednet_lite_128_v1.pt

export_seg() {  # training checkpoint, slim checkpoint the agents load
  .venv/bin/python -c 'import sys; from xgx.perception.segmenter import export_model as e; e(*sys.argv[1:])' "$1" "$2"
}

# The first segmenter (generator-v5 houses; re-evaluated on v6). The last-mile comparisons use
# the exploit module's paper rules, as when they were measured. Training took about 20 minutes
# of wall time here (2 shared cores), the evaluation about as long.
first_train() {
  local run=runs/segmenter/rednet_lite_128
  # 4000 frames from training houses 0-99 (128x128), 2200 steps of batch 16; --resume "$run"
  # continues an interrupted run from its latest.pt
  $XGX segmenter train --frames.houses 100 --frames.frames-per-house 40 --optim.steps 2200 \
    --max-minutes 24 --run-dir "$run"
  export_seg "$run/latest.pt" "$SEG_V1"
}

first_eval() {
  # 600 frames of validation houses 1000000-1000049 + 200 last-mile episodes of the same houses,
  # each run with ground-truth and with learned semantics (camera 128x128, the training resolution)
  $XGX segmenter eval --checkpoint "$SEG_V1" \
    --lastmile-episodes 200 --lastmile-houses 50 --exploit-rules paper --no-progress \
    --out results/objectnav/segmenter_v1.json --examples-png results/objectnav/segmenter_v1_examples.png
  # each --out X.json also writes X_lastmile_episodes.jsonl.gz, the last-mile episodes' records:
  # results/objectnav/segmenter_v1_lastmile_episodes.jsonl.gz here, the ones named in the loops
  # below (made as segmenter.json and its companions, renamed when the recipe's took the name)
}

thresholds() {
  # the same checkpoint and episodes with stricter masks: confidence threshold 0.7 / 0.9, and
  # predicted regions under 32 pixels dropped (the phase switch and the exploit module unchanged)
  for t in 0.7 0.9; do
    $XGX segmenter eval --checkpoint "$SEG_V1" --threshold $t \
      --lastmile-episodes 200 --lastmile-houses 50 --exploit-rules paper --no-progress --examples 0 \
      --out results/objectnav/segmenter_threshold$t.json
    # + results/objectnav/segmenter_threshold${t}_lastmile_episodes.jsonl.gz
  done
  for t in 0.5 0.9; do
    $XGX segmenter eval --checkpoint "$SEG_V1" --threshold $t \
      --min-component-pixels 32 --lastmile-episodes 200 --lastmile-houses 50 --exploit-rules paper --no-progress \
      --examples 0 --out results/objectnav/segmenter_threshold${t}_min32.json
    # + results/objectnav/segmenter_threshold${t}_min32_lastmile_episodes.jsonl.gz
  done
}

# The agent-view recipe (configs/segmenter_agent_views.yaml): trained from scratch on 20,000
# frames of generator-v6 training houses 0-499, validated on 2,000 frames of validation houses
# 1000000-1000099 sampled the same way; 20,000 steps of batch 32 (32 epochs) of RedNetLite
# 8-16-32-96 with one-convolution stem and depth stages (4.2 ms per 128x128 frame on one core,
# `speed`). Wall time on these 2 cores, from measured pieces of the recipe at toy size
# (`xgx segmenter train --config configs/segmenter_agent_views.yaml --frames.houses 10
# --val-frames.houses 10 --optim.steps 150 --eval-every 75`): 0.72 s per step at load average
# 6-7 (two RL training processes and other evaluations); 0.35 s at 2.6-3 (the RL processes
# alone; 25 steps of a slightly heavier variant, full residual depth stages); frames ~120 per second with their view sampling (22,000: ~3-6 min, cached under
# data/segmenter/, rendered again on a fresh machine); the validation mIoU every 2,000 steps,
# ~15 s each. So 20,000 steps take 2 to 4 hours, and the evaluation (2,000 frames, calibration,
# timing, 200 last-mile episodes twice) another 25-45 min: 2 or 3 pieces of `recipe 150`, the
# last of which finishes the run and evaluates it. Each piece copies the run's latest.pt to
# $REC/latest.pt (committed: a fresh machine resumes from it) and appends a line to
# $REC/sessions.jsonl (step, finished, training seconds, commit).
REC=results/objectnav/segmenter_agent_views
RUN=runs/segmenter/agent_views_128

# One piece of a segmenter training of at most MINUTES, resumed on every call: from the run
# folder, else (a fresh machine) from the committed piece REC/latest.pt; each piece is copied to
# REC/latest.pt (one per run, replaced) and logged in REC/sessions.jsonl. Exit status 0 once
# the run is finished.
train_piece() {  # config, REC, RUN, minutes
  local config=$1 rec=$2 run=$3
  mkdir -p "$rec"
  local start=(--config "$config" --run-dir "$run")
  if [ -f "$run/latest.pt" ]; then
    start=(--resume "$run")
  elif [ -f "$rec/latest.pt" ]; then
    start=(--resume "$rec/latest.pt" --run-dir "$run")  # a fresh machine: the committed piece
  fi
  # THREADS: torch threads of this piece (default 1: the machine is usually shared; 2 when
  # nothing else runs on the 2 cores)
  $XGX segmenter train "${start[@]}" --torch-threads "${THREADS:-1}" --max-minutes "$4" \
    --no-progress >"$rec/train.json"
  cp "$run/latest.pt" "$rec/latest.pt"
  .venv/bin/python -c 'import json, subprocess, sys, time
s = json.load(open(sys.argv[1]))
line = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "step": s["step"], "finished": s["finished"],
        "train_seconds": s["train_seconds"],
        "commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()}
open(sys.argv[2], "a").write(json.dumps(line) + "\n")' "$rec/train.json" "$rec/sessions.jsonl"
  .venv/bin/python -c 'import json, sys; sys.exit(0 if json.load(open(sys.argv[1]))["finished"] else 1)' "$rec/train.json"
}

# The recipe's pieces: results/objectnav/segmenter_agent_views/{latest.pt,train.json,sessions.jsonl}
recipe() {  # minutes
  if train_piece configs/segmenter_agent_views.yaml "$REC" "$RUN" "$1"; then
    recipe_eval
  else
    echo "segmenter recipe: not finished ($REC/train.json); run 'benchmarks/segmenter.sh recipe MINUTES' again"
  fi
}

# The recipe's longer schedule (configs/segmenter_agent_views_long.yaml: from the recipe's
# finished weights, houses 0-999, 10,000 more steps), in pieces like `recipe`:
# results/objectnav/segmenter_agent_views_long/{latest.pt,train.json,sessions.jsonl}
REC_LONG=results/objectnav/segmenter_agent_views_long
RUN_LONG=runs/segmenter/agent_views_long_128
long() {  # minutes
  if ! train_piece configs/segmenter_agent_views_long.yaml "$REC_LONG" "$RUN_LONG" "$1"; then
    echo "segmenter long: not finished ($REC_LONG/train.json); run 'benchmarks/segmenter.sh long MINUTES' again"
  fi
}

# The shipped segmenter taught the 4:3 camera too (configs/segmenter_cameras.yaml: from SEG's
# weights, its 40,000 square frames and 20,000 of a 160x120 camera resized to 128x128 as at
# inference, 5,000 steps), in pieces like `recipe`:
# results/objectnav/segmenter_cameras/{latest.pt,train.json,sessions.jsonl}
REC_CAM=results/objectnav/segmenter_cameras
RUN_CAM=runs/segmenter/cameras_128
cameras() {  # minutes
  if ! train_piece configs/segmenter_cameras.yaml "$REC_CAM" "$RUN_CAM" "$1"; then
    echo "segmenter cameras: not finished ($REC_CAM/train.json); run 'benchmarks/segmenter.sh cameras MINUTES' again"
  fi
}

# The cameras run's network against SEG's on validation frames: exported and calibrated as
# SEG was ($REC_CAM/candidate.pt, candidate_calibration.json), then both scored on the 600
# frames of `xgx segmenter eval`'s default (validation houses 1000000-1000049) at 128x128 and at
# 640x480 ({shipped,candidate}_{128,640x480}.json), the candidate on its own 2,000 validation
# frames (candidate_val.json, as segmenter.json's), and crop_check.json. No last mile, no
# timing (the network is SEG's). ~10 min
cameras_eval() {
  local cand=$REC_CAM/candidate.pt cam name ckpt
  export_seg "$REC_CAM/latest.pt" "$cand"
  $XGX segmenter calibrate --checkpoint "$cand" --write --no-progress \
    --out "$REC_CAM/candidate_calibration.json"
  for cam in 128 640x480; do
    for name in shipped candidate; do
      ckpt=$SEG
      [ "$name" = candidate ] && ckpt=$cand
      $XGX segmenter eval --checkpoint "$ckpt" --camera "$cam" --lastmile-episodes 0 \
        --inference-runs 0 --examples 0 --no-progress --out "$REC_CAM/${name}_${cam}.json"
    done
  done
  $XGX segmenter eval --checkpoint "$cand" --frames-from-checkpoint --lastmile-episodes 0 \
    --inference-runs 0 --examples 0 --no-progress --out "$REC_CAM/candidate_val.json"
  # both on the central 96 rows of the 128x128 frames (the 640x480 camera's field of view),
  # seen in the full frame and alone: what the view costs, apart from the resize
  .venv/bin/python benchmarks/segmenter_crop_check.py "$SEG" "$cand" >"$REC_CAM/crop_check.json"
}

recipe_eval() {
  export_seg "$REC/latest.pt" "$SEG"
  calibrate
  evaluate
}

# SEG's probability calibration (xgx.perception.calibration): a temperature and class biases
# fitted on 2,000 frames of training houses 1000-1099 (sampled as the validation frames; no
# segmenter trained on them), recorded in SEG; it drops SEG's operating point.
calibrate() {
  $XGX segmenter calibrate --checkpoint "$SEG" --write --no-progress \
    --out results/objectnav/segmenter_calibration.json
}

evaluate() {
  # the run's own 2,000 validation frames; calibration (15 bins), 300 timed single frames; the
  # last-mile comparison as the first segmenter's (200 episodes, paper rules, 128x128)
  $XGX segmenter eval --checkpoint "$SEG" --frames-from-checkpoint \
    --lastmile-episodes 200 --lastmile-houses 50 --exploit-rules paper --no-progress \
    --reliability-png results/objectnav/segmenter_reliability.png \
    --out results/objectnav/segmenter.json --examples-png results/objectnav/segmenter_examples.png
  # + results/objectnav/segmenter_lastmile_episodes.jsonl.gz
}

# The choice between the finished runs (on validation frames): each exported and calibrated as
# SEG would be, under runs/segmenter/candidates/, then scored on the recipe's 2,000 validation
# frames (no last mile, no timing: the network is the same) ->
# results/objectnav/segmenter_candidates/{recipe,long}.json and
# results/objectnav/segmenter_candidates/{recipe,long}_calibration.json. The rule: the higher
# validation mIoU. `adopt NAME` makes that run SEG (export, calibration, evaluation).
candidates() {
  local dir=runs/segmenter/candidates out=results/objectnav/segmenter_candidates name
  mkdir -p "$dir" "$out"
  for name in recipe long; do
    local rec=$REC
    [ "$name" = long ] && rec=$REC_LONG
    export_seg "$rec/latest.pt" "$dir/$name.pt"
    $XGX segmenter calibrate --checkpoint "$dir/$name.pt" --write --no-progress \
      --out "$out/${name}_calibration.json"
    $XGX segmenter eval --checkpoint "$dir/$name.pt" --frames-from-checkpoint \
      --lastmile-episodes 0 --inference-runs 0 --examples 0 --no-progress \
      --out "$out/$name.json"
  done
}

adopt() {  # recipe | long
  case "$1" in
    recipe) export_seg "$REC/latest.pt" "$SEG" ;;
    long) export_seg "$REC_LONG/latest.pt" "$SEG" ;;
    *) echo "adopt: recipe or long" >&2; exit 2 ;;
  esac
  calibrate
  evaluate
}

# The operating point of $SEG (issue 18 item 3; benchmarks/segmenter_operating_point.py, whose
# docstring has the grid, the criterion and why houses 900000-900049): 18 points, then the
# best of them with the mask eroded by 1, 2 and 3 pixels (goal_erode_px) and with a nearer look,
# each an `xgx eval --agent policy` of results/objectnav/xgx_cpu.pt with the exploit module and
# the segmenter on 100 whole episodes (made on first use: data/objectnav/train_oppoint_g6_50x2.json.gz);
# then the points tied with the best on success again on 300 whole episodes of houses
# 900050-900199 (data/objectnav/train_lookcheck_g6_150x2.json.gz, the look-check's), chosen
# over all 400; resumed point by point under runs/segmenter_operating_point/. The chosen point is recorded in
# $SEG (weights untouched), so `--agent policy segmenter=$SEG` runs at it by default; a later
# export_seg (new weights) or calibrate (new probabilities) leaves a file without one, and this
# stage is to be run again.
operating_point() {
  .venv/bin/python benchmarks/segmenter_operating_point.py --segmenter "$SEG" --jobs 2 --write \
    --out results/objectnav/segmenter_operating_point.json
}

# Issue 18's last-mile bar: the 500 validation starts of benchmarks/exploit_lastmile.sh (goal
# visible within 2.5 m; 100 houses), the exploit module's default rules and SEG at the operating
# point its checkpoint records (`operating-point` first), against ground-truth masks on the same
# starts. Both at 128x128, the segmenter's resolution: the committed ground-truth 0.974 of
# results/objectnav/exploit_lastmile.json is the 640x480 camera and the rules of then ('range').
lastmile() {
  local data=data/objectnav/val_lastmile_g6_500.json.gz
  [ -f "$data" ] || $XGX dataset make --split val --rules.last-mile --houses 100 \
    --episodes-per-house 5 --out "$data"
  mkdir -p results/objectnav/segmenter_lastmile
  local common=(--dataset "$data" --episodes 500 --camera 128 --jobs 2 --json --no-progress --overwrite)
  # LEARNED_ONLY=1: the learned runs only (the ground-truth ones do not depend on SEG)
  local gt=${LEARNED_ONLY:-0}
  [ "$gt" = 1 ] || $XGX eval --agent exploit_lastmile "${common[@]}" \
    --out-dir runs/eval/segmenter_lastmile_gt >results/objectnav/segmenter_lastmile/ground_truth.json
  $XGX eval --agent exploit_lastmile_learned --agent-option checkpoint="$SEG" "${common[@]}" \
    --out-dir runs/eval/segmenter_lastmile_learned >results/objectnav/segmenter_lastmile/learned.json
  gzip -c runs/eval/segmenter_lastmile_learned/episodes.jsonl \
    >results/objectnav/segmenter_lastmile/learned_episodes.jsonl.gz
  # who stopped in each failure (the scan explorer's give-up beside another object counts as a
  # stop at a wrong object), and the nearer looks
  .venv/bin/python benchmarks/lastmile_failures.py \
    results/objectnav/segmenter_lastmile/learned_episodes.jsonl.gz \
    --out results/objectnav/segmenter_lastmile/learned_failures.json >/dev/null
  # the same point without its nearer look (verify_steps 0): what the look buys
  $XGX eval --agent exploit_lastmile_learned --agent-option checkpoint="$SEG" verify_steps=0 \
    "${common[@]}" --out-dir runs/eval/segmenter_lastmile_learned_verify0 \
    >results/objectnav/segmenter_lastmile/learned_verify0.json
  .venv/bin/python benchmarks/lastmile_failures.py \
    runs/eval/segmenter_lastmile_learned_verify0/episodes.jsonl \
    --out results/objectnav/segmenter_lastmile/learned_verify0_failures.json >/dev/null
  # the mask's erosion (goal_erode_px, part of the operating point) on both, every other
  # setting as above: what it buys on these starts
  for e in 0 1 2 3; do
    $XGX eval --agent exploit_lastmile_learned --agent-option checkpoint="$SEG" goal_erode_px=$e \
      "${common[@]}" --out-dir runs/eval/segmenter_lastmile_learned_erode$e \
      >results/objectnav/segmenter_lastmile/learned_erode$e.json
    [ "$gt" = 1 ] || $XGX eval --agent exploit_lastmile --agent-option goal_erode_px=$e "${common[@]}" \
      --out-dir runs/eval/segmenter_lastmile_gt_erode$e >results/objectnav/segmenter_lastmile/ground_truth_erode$e.json
  done
}

# The nearer look (verify_steps, off at SEG's point: on the training-house episodes it did not
# help) on the same 500 last-mile starts, at SEG's point otherwise: what it buys where the explorer
# only turns on the spot (results/objectnav/segmenter_lastmile/learned_verify{5,10,20}.json and
# their failure splits, learned_verify{5,10,20}_failures.json)
lastmile_looks() {
  local data=data/objectnav/val_lastmile_g6_500.json.gz
  local common=(--dataset "$data" --episodes 500 --camera 128 --jobs 2 --json --no-progress --overwrite)
  for v in 5 10 20; do
    $XGX eval --agent exploit_lastmile_learned --agent-option checkpoint="$SEG" verify_steps=$v \
      "${common[@]}" --out-dir runs/eval/segmenter_lastmile_learned_verify$v \
      >results/objectnav/segmenter_lastmile/learned_verify$v.json
    .venv/bin/python benchmarks/lastmile_failures.py \
      runs/eval/segmenter_lastmile_learned_verify$v/episodes.jsonl \
      --out results/objectnav/segmenter_lastmile/learned_verify${v}_failures.json >/dev/null
  done
}

# The look again on a larger set of whole episodes in training houses than the sweep's: 300 of
# houses 900050-900199 (2 each; no file that trained or tuned anything uses them, nor the
# sweep), the shipped agent and SEG at its point, with and without a look of 10 steps ->
# results/objectnav/segmenter_look_check/verify{0,10}.json. Not a choice by the sweep's rule (its
# episodes are the sweep's own): the evidence on whether the look costs whole episodes anything.
look_check() {
  local data=data/objectnav/train_lookcheck_g6_150x2.json.gz
  [ -f "$data" ] || $XGX dataset make --split train --houses 150 --episodes-per-house 2 \
    --first-house 900050 --out "$data"
  mkdir -p results/objectnav/segmenter_look_check
  for v in 0 10; do
    $XGX eval --agent policy --agent-option checkpoint=results/objectnav/xgx_cpu.pt exploit=true \
      segmenter="$SEG" verify_steps=$v --dataset "$data" --camera 128 --jobs 2 --json \
      --no-progress --overwrite --out-dir runs/eval/segmenter_look_check_verify$v \
      >results/objectnav/segmenter_look_check/verify$v.json
  done
}

# The network's runtimes side by side on whole evaluations (the default became onnxruntime):
# the 500 last-mile starts of `lastmile` and XGX (c) on the 400 validation episodes of the
# benchmark, each run with segmenter_runtime=onnxruntime at the point both ran before it (3
# frames at 0.8, no erosion, no look; every setting explicit, so the point SEG records does not
# enter), their records compared with those of the same evaluations run as torchscript, the
# default then: results/objectnav/segmenter_runtime/{lastmile,scale_c}_torchscript_episodes.jsonl.gz
# (copies of the committed runs' records; README.md there) ->
# results/objectnav/segmenter_runtime/{lastmile,scale_c}_onnxruntime_episodes.jsonl.gz and
# {lastmile,scale_c}_same.json (benchmarks/compare_episodes.py; traces left out). ~15 min
runtime_check() {
  local out=results/objectnav/segmenter_runtime
  local point=(threshold=0.5 min_component_pixels=0 goal_evidence=true confirm_frames=3
    confirm_probability=0.8 verify_steps=0 goal_erode_px=0)
  mkdir -p "$out"
  $XGX eval --agent exploit_lastmile_learned --agent-option checkpoint="$SEG" \
    segmenter_runtime=onnxruntime "${point[@]}" --dataset data/objectnav/val_lastmile_g6_500.json.gz \
    --episodes 500 --camera 128 --jobs 2 --json --no-progress --overwrite \
    --out-dir runs/eval/segmenter_runtime_lastmile_onnxruntime >"$out/lastmile_onnxruntime.json"
  gzip -c runs/eval/segmenter_runtime_lastmile_onnxruntime/episodes.jsonl \
    >"$out/lastmile_onnxruntime_episodes.jsonl.gz"
  $XGX eval --agent policy --agent-option \
    checkpoint=results/objectnav/stop_owner/scale/xgx_exploit_behaviour_s0/latest.pt exploit=true \
    exploit_rules=clear_line segmenter="$SEG" segmenter_runtime=onnxruntime "${point[@]}" \
    --dataset data/objectnav/val_g6_100x4.json.gz --episodes 400 --jobs 2 --camera 128 \
    --no-progress --overwrite --out-dir runs/eval/segmenter_runtime_scale_c_onnxruntime --json \
    >"$out/scale_c_onnxruntime.json"
  gzip -c runs/eval/segmenter_runtime_scale_c_onnxruntime/episodes.jsonl \
    >"$out/scale_c_onnxruntime_episodes.jsonl.gz"
  for run in lastmile scale_c; do
    .venv/bin/python benchmarks/compare_episodes.py "$out/${run}_torchscript_episodes.jsonl.gz" \
      "$out/${run}_onnxruntime_episodes.jsonl.gz" --ignore trace >"$out/${run}_same.json"
  done
}

case "${1:-first}" in
  first) first_train; first_eval; thresholds ;;
  recipe) recipe "$2" ;;
  recipe-eval) recipe_eval ;;
  long) long "$2" ;;
  cameras) cameras "$2" ;;
  cameras-eval) cameras_eval ;;
  candidates) candidates ;;
  adopt) adopt "$2" ;;
  calibrate) calibrate ;;
  evaluate) evaluate ;;
  operating-point) operating_point ;;
  lastmile) lastmile ;;
  lastmile-looks) lastmile_looks ;;
  look-check) look_check ;;
  runtime-check) runtime_check ;;
  speed) .venv/bin/python benchmarks/segmenter_speed.py --out "$OUT/segmenter_speed.json" ;;  # -> results/objectnav/segmenter_speed.json
  *) sed -n 2,26p "$0"; exit 2 ;;
esac
