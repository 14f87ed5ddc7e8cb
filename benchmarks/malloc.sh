#!/usr/bin/env bash
# Issue 17: glibc's thresholds as every `xgx` command now sets them (`xgx.utils.memory`) against
# the system's allocator as before (XGX_SYSTEM_MALLOC=1), run one after the other on this
# machine: the policy step at 128x128 and 640x480 (benchmarks/policy_speed.py), `xgx bench train`
# in issue 17's configuration at one process (twice each, alternating), and the shipped agent on
# 40 val episodes (wall time, page faults, per-episode equality). Writes
# results/objectnav/malloc/ (ab.json and the raw outputs). About 6 minutes; idle machine.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
OUT=results/objectnav/malloc
VAL=data/objectnav/val_g6_100x4.json.gz
mkdir -p "$OUT"
[ -f "$VAL" ] || .venv/bin/xgx dataset make --split val --houses 100 --episodes-per-house 4 --out "$VAL"
arm() {  # system|tuned command...: the command under that allocator setting
  local mode=$1
  shift
  if [ "$mode" = system ]; then
    env -u MALLOC_MMAP_THRESHOLD_ -u MALLOC_TRIM_THRESHOLD_ XGX_SYSTEM_MALLOC=1 "$@"
  else
    env -u XGX_SYSTEM_MALLOC -u MALLOC_MMAP_THRESHOLD_ -u MALLOC_TRIM_THRESHOLD_ "$@"
  fi
}
for mode in system tuned; do
  arm $mode .venv/bin/python benchmarks/policy_speed.py --runs 200 >"$OUT/policy_speed_$mode.json" 2>/dev/null
done
for rep in 1 2; do
  for mode in system tuned; do
    arm $mode /usr/bin/time -f '{"wall_s": %e, "minor_faults": %R}' -o "$OUT/bench_train_${mode}_$rep.time" \
      .venv/bin/xgx bench train --mode xgx --vector sync --nproc 1 --num-envs 4 --rollout-steps 32 \
      --updates 6 --warmup-updates 2 --json >"$OUT/bench_train_${mode}_$rep.json" 2>/dev/null
  done
done
for mode in system tuned; do
  arm $mode /usr/bin/time -f '{"wall_s": %e, "minor_faults": %R}' -o "$OUT/eval_$mode.time" \
    .venv/bin/xgx eval --agent policy --agent-option checkpoint=results/objectnav/xgx_cpu.pt \
    --dataset "$VAL" --episodes 40 --camera 128 --jobs 1 --no-progress --json --overwrite \
    --out-dir "runs/eval/malloc_$mode" >"$OUT/eval_$mode.json"
done
.venv/bin/python benchmarks/compare_episodes.py runs/eval/malloc_system/episodes.jsonl \
  runs/eval/malloc_tuned/episodes.jsonl >"$OUT/eval_same.json"
.venv/bin/python - "$OUT" >"$OUT/ab.json" <<'PY'
import json, sys
from pathlib import Path
out = Path(sys.argv[1])
def last_json(path):  # the JSON object a command printed (bench train prints a table first)
    text = path.read_text()
    return json.loads(text[text.index("{"):text.rindex("}") + 1])
row = {}
for mode in ("system", "tuned"):
    speed = json.loads((out / f"policy_speed_{mode}.json").read_text())["rows"]
    bench = [last_json(out / f"bench_train_{mode}_{r}.json")["rows"][0] for r in (1, 2)]
    times = [json.loads((out / f"bench_train_{mode}_{r}.time").read_text()) for r in (1, 2)]
    ev = json.loads((out / f"eval_{mode}.json").read_text())
    row[mode] = {
        "policy_step_cpu_median_ms": {k: {r: v[r]["cpu_median_ms"] for r in ("eager", "onnxruntime", "prepare only")} for k, v in speed.items()},
        "bench_train_steps_per_s": [b["steps_per_s"] for b in bench],
        "bench_train_learner_ms_per_sample": [b["learner_ms_per_sample"] for b in bench],
        "bench_train_ms_per_env_step": [b["ms_per_env_step"] for b in bench],
        "bench_train_process": times,
        "eval_40_seconds": ev["seconds"],
        "eval_40_process": json.loads((out / f"eval_{mode}.time").read_text()),
        "eval_40_success": ev["success"], "eval_40_spl": ev["spl"],
    }
same = json.loads((out / "eval_same.json").read_text())
print(json.dumps({"command": "benchmarks/malloc.sh", "arms": row,
                  "eval_40_identical_per_episode": same["identical"]}, indent=1))
PY
cat "$OUT/ab.json"
