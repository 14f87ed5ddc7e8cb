#!/usr/bin/env bash
# Issue 17: the shipped XGX agent (paper rules, the benchmark's XGX row) on the 400 val episodes
# with `xgx eval --jobs 2` and `--jobs 1`: wall time, per-episode equality of the two, and the
# summary beside the committed row (results/objectnav/finetune/eval_c_xgx.json, evaluated before
# per-episode random streams: its samples differ, so within its interval, not equal). An
# evaluation whose summary exists is kept (rerun after `rm -r runs/eval/xgx_val400_jobs*`).
# Writes results/objectnav/eval_jobs.json. About 7 minutes on 2 idle cores.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
VAL=data/objectnav/val_g6_100x4.json.gz
[ -f "$VAL" ] || .venv/bin/xgx dataset make --split val --houses 100 --episodes-per-house 4 --out "$VAL"
ev() {  # jobs
  [ -s "runs/eval/xgx_val400_jobs$1/summary.json" ] && return 0
  .venv/bin/xgx eval --agent policy --agent-option checkpoint=results/objectnav/xgx_cpu.pt exploit=true \
    exploit_rules=paper --dataset "$VAL" --episodes 400 --camera 128 --no-progress --json --trace \
    --jobs "$1" --overwrite --out-dir "runs/eval/xgx_val400_jobs$1" > /dev/null
}
ev 2
ev 1
.venv/bin/python - > results/objectnav/eval_jobs.json <<'PY'
import json, subprocess, sys
def summary(path):
    d = json.load(open(path))
    return {k: d[k] for k in ("episodes", "jobs", "seconds", "success", "success_ci95", "spl", "spl_ci95", "command") if k in d}
same = subprocess.run([sys.executable, "benchmarks/compare_episodes.py", "runs/eval/xgx_val400_jobs1/episodes.jsonl",
                       "runs/eval/xgx_val400_jobs2/episodes.jsonl"], capture_output=True, text=True, check=True)
print(json.dumps({"command": "benchmarks/eval_jobs.sh",
                  "jobs_2": summary("runs/eval/xgx_val400_jobs2/summary.json"),
                  "jobs_1": summary("runs/eval/xgx_val400_jobs1/summary.json"),
                  "jobs_1_vs_jobs_2": json.loads(same.stdout),
                  "committed_row_before_per_episode_streams": summary("results/objectnav/finetune/eval_c_xgx.json")}, indent=1))
PY
cat results/objectnav/eval_jobs.json
