#!/usr/bin/env bash
# Throughput of `xgx train` (issues 6 and 17): env steps/s with 1 and 2 processes on this 2-core
# machine, 4 environments per process at 128x128, a fresh cpu-preset policy, XGX and PPO mode,
# at this checkout and at BASE (default 4222ffd, before the throughput work), back to back in
# one run, BASE from a git worktree with its own `xgx bench train`. This checkout's rows carry
# the time per env step by part (sim, exploit, vector, obs, policy, teacher) and the learner's
# per sample and per epoch; BASE's bench reports rollout / env / learner seconds per update.
# Run on an idle machine (check `uptime`; every row records the load); about 8 minutes.
#   benchmarks/train_bench.sh [BASE]
#   sync:  each process steps its environments itself (one core per process)
#   async: environments in subprocesses (K=1 already uses both cores)
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
BASE=${1:-4222ffd}
OUT=results/objectnav/bench_train.json
tmp=$(mktemp -d)
trap 'git worktree remove --force "$tmp/base" >/dev/null 2>&1 || true; rm -rf "$tmp"' EXIT
git worktree add --detach "$tmp/base" "$BASE" >/dev/null 2>&1
ARGS=(--nproc 1 2 --num-envs 4 --rollout-steps 32 --updates 6 --warmup-updates 2 --json)
row() {  # label, then the command
  local label=$1
  shift
  echo "{\"label\": \"$label\", \"uptime\": \"$(uptime)\", \"result\": $("$@")}" >>"$tmp/rows.jsonl"
}
base() { (cd "$tmp/base" && PYTHONPATH="$tmp/base/src" "$OLDPWD/.venv/bin/python" -m xgx.cli "$@"); }
# this checkout's xgx rows hand over as BASE did (the paper's `xgx`), and once more as `xgx train`
# does by default since issue 21 (`frontier`: a larger map, a dearer exploit phase)
for mode in xgx ppo; do
  row "base $BASE, $mode, sync" base bench train --mode "$mode" --vector sync "${ARGS[@]}"
  row "this checkout, $mode, sync" .venv/bin/xgx bench train --mode "$mode" --vector sync \
    --handover xgx "${ARGS[@]}"
done
row "this checkout, xgx, async" .venv/bin/xgx bench train --mode xgx --vector async \
  --handover xgx "${ARGS[@]}"
row "this checkout, xgx, sync, handover frontier" .venv/bin/xgx bench train --mode xgx \
  --vector sync --handover frontier "${ARGS[@]}"
.venv/bin/python - "$tmp/rows.jsonl" "$BASE" "$(git rev-parse --short HEAD)" >"$OUT" <<'PY'
import json, sys
rows = [json.loads(line) for line in open(sys.argv[1])]
print(json.dumps({"base": sys.argv[2], "head": sys.argv[3], "runs": rows,
                  "command": "benchmarks/train_bench.sh " + sys.argv[2]}, indent=2))
PY
cat "$OUT"
