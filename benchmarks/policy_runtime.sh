#!/usr/bin/env bash
# Issue 17: the explorer policy's step under ONNX Runtime (`xgx.policy.runtime`, the default for
# a checkpoint since this stage) against eager PyTorch (the default before).
#   benchmarks/policy_runtime.sh speed  # per-step time, interleaved (~1 min; idle machine)
#   benchmarks/policy_runtime.sh same   # the shipped agent on the 400 val episodes under each
#                                       # runtime, ground truth and the learned segmenter: wall
#                                       # time and per-episode equality (~35 min on 2 cores)
# Writes results/objectnav/policy_runtime/. An evaluation whose summary exists is kept (rerun
# after `rm -r runs/eval/policy_runtime_*`). CPU only; check `uptime` first.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
OUT=results/objectnav/policy_runtime
VAL=data/objectnav/val_g6_100x4.json.gz
AGENT=results/objectnav/xgx_cpu.pt
SEG=results/objectnav/segmenter_rednet_lite_128.pt
mkdir -p "$OUT"

ev() {  # name runtime [agent options...]
  local name=$1
  local runtime=$2
  local run=runs/eval/policy_runtime_${name}_${runtime}
  shift 2
  [ -f "$VAL" ] || $XGX dataset make --split val --houses 100 --episodes-per-house 4 --out "$VAL"
  if [ ! -s "$run/summary.json" ]; then
    $XGX eval --agent policy --agent-option checkpoint="$AGENT" policy_runtime="$runtime" "$@" \
      --dataset "$VAL" --episodes 400 --camera 128 --jobs 2 --no-progress --json --overwrite \
      --out-dir "$run" >/dev/null
  fi
  cp "$run/summary.json" "$OUT/${name}_${runtime}.json"
  gzip -nc "$run/episodes.jsonl" >"$OUT/${name}_${runtime}_episodes.jsonl.gz"
}

same() {
  # the shipped agent as `xgx eval` runs it (exploit module on, its defaults): ground-truth
  # semantics, then the learned segmenter at its recorded point (the benchmark's learned row)
  for runtime in eager onnxruntime; do
    ev gt "$runtime"
  done
  for runtime in eager onnxruntime; do
    ev seg "$runtime" segmenter="$SEG"
  done
  for name in gt seg; do
    .venv/bin/python benchmarks/compare_episodes.py "$OUT/${name}_eager_episodes.jsonl.gz" \
      "$OUT/${name}_onnxruntime_episodes.jsonl.gz" >"$OUT/${name}_same.json"
  done
}

case "${1:-}" in
  speed) .venv/bin/python benchmarks/policy_speed.py --out "$OUT/speed.json" ;;  # -> results/objectnav/policy_runtime/speed.json
  same) same ;;
  *) sed -n 2,9p "$0"; exit 2 ;;
esac
