#!/usr/bin/env bash
# The environment side of an XGX training step (resets; guided env steps with a fresh policy's
# random actions), benchmarks/env_side.py, at this checkout and at BASE (default 7421730, the
# commit before the reset caches), one process each, back to back: base; first visits of the
# houses (an empty scene store); visits of stored houses; with scene_repeat_episodes=4; at the
# policy's 64x64 input resolution. About 3 minutes; check `uptime` first (the numbers are this
# machine's at that moment).
#   benchmarks/env_side.sh [BASE]
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
BASE=${1:-7421730}
OUT=${OUT:-results/objectnav/bench_env_side.json}
tmp=$(mktemp -d)
trap 'git worktree remove --force "$tmp/base" >/dev/null 2>&1 || true; rm -rf "$tmp"' EXIT
git worktree add --detach "$tmp/base" "$BASE" >/dev/null 2>&1
train=$(.venv/bin/python -c 'from xgx.envs.objectnav import dataset as ds; print(ds.default_split("train"))')
bench() { # label, then the environment and options of env_side.py
  local label=$1
  shift
  echo "{\"label\": \"$label\", \"result\": $(env "$@")}" >>"$tmp/rows.jsonl"
}
py=.venv/bin/python
bench "base $BASE, 128" PYTHONPATH="$tmp/base/src" $py benchmarks/env_side.py --dataset "$train"
bench "128, first visits" XGX_DATA_DIR="$tmp/data" $py benchmarks/env_side.py --dataset "$train"
bench "128, stored houses" XGX_DATA_DIR="$tmp/data" $py benchmarks/env_side.py --dataset "$train"
bench "128, stored, scene repeat 4" XGX_DATA_DIR="$tmp/data" $py benchmarks/env_side.py --dataset "$train" --scene-repeat 4
bench "base $BASE, 64x64" PYTHONPATH="$tmp/base/src" $py benchmarks/env_side.py --dataset "$train" --camera 64x64
bench "64x64, stored houses" XGX_DATA_DIR="$tmp/data" $py benchmarks/env_side.py --dataset "$train" --camera 64x64
bench "64x64, stored, scene repeat 4" XGX_DATA_DIR="$tmp/data" $py benchmarks/env_side.py --dataset "$train" --camera 64x64 --scene-repeat 4
$py - "$tmp/rows.jsonl" "$BASE" >"$OUT" <<'PY'
import json, subprocess, sys
rows = [json.loads(line) for line in open(sys.argv[1])]
commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
print(json.dumps({"commit": commit, "base": sys.argv[2], "command": "benchmarks/env_side.sh", "runs": rows}, indent=1))
PY
echo "wrote $OUT"
