#!/usr/bin/env bash
# Issue 20: the GPU path, on a machine with an NVIDIA accelerator (at most ~10 minutes):
#   1. the test suite's CUDA-marked tests (pytest -m cuda: tiny train / resume / eval / MiniGrid
#      on the GPU, the rollout loop and PPO on CUDA against the CPU);
#   2. `xgx bench env` with MuJoCo rendering through EGL (the NVIDIA driver's libEGL_nvidia when
#      present: the JSON records the GL vendor/renderer seen, to show which one rendered);
#   3. `xgx bench train` with the policy and learner on the GPU for the `cpu` preset (64x64) and
#      the `paper` preset (ResNet-50 half width at 256x256, GRU 2x2048), XGX mode, 1 process.
# Writes results/gpu/{pytest_cuda.txt,gl.json,bench_env.json,bench_train_cpu.json,bench_train_paper.json}.
#   benchmarks/gpu_check.sh        (after `make venv`; no GPU: it says so and exits 2)
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
PY=.venv/bin/python
XGX=.venv/bin/xgx
OUT=results/gpu
if ! $PY -c 'import sys, torch; sys.exit(0 if torch.cuda.is_available() else 1)'; then
  echo "gpu_check: no CUDA device visible to torch; run this on a machine with a GPU" >&2
  exit 2
fi
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv > "$OUT/nvidia_smi.csv" || true
timeout 300 .venv/bin/pytest -q -m cuda -p no:cacheprovider 2>&1 | tee "$OUT/pytest_cuda.txt"
# which EGL/GL implementation MuJoCo renders with (GPU driver or Mesa llvmpipe)
$PY - > "$OUT/gl.json" <<'PYGL'
import json, mujoco
from OpenGL import GL
ctx = mujoco.GLContext(64, 64)
ctx.make_current()
print(json.dumps({k: GL.glGetString(v).decode() for k, v in
                  {"vendor": GL.GL_VENDOR, "renderer": GL.GL_RENDERER, "version": GL.GL_VERSION}.items()}))
ctx.free()
PYGL
cat "$OUT/gl.json"
timeout 180 $XGX bench env --resolution 128 --steps 2000 --houses 5 --json --out "$OUT/bench_env.json"
timeout 150 $XGX bench train --nproc 1 --device cuda --preset cpu --camera 128 --json > "$OUT/bench_train_cpu.json"
timeout 240 $XGX bench train --nproc 1 --device cuda --preset paper --camera 256 --num-envs 2 \
  --rollout-steps 16 --updates 3 --warmup-updates 1 --json > "$OUT/bench_train_paper.json"
cat "$OUT"/bench_train_*.json
