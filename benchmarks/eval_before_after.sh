#!/usr/bin/env bash
# Issue 17: the shipped XGX agent (paper rules, the benchmark's XGX row) on the 400 val episodes
# with `xgx eval --jobs 2`, at BASE (default 0718692, before this round's reset and coverage
# changes; from a git worktree) and at this checkout, back to back: wall time of each and
# per-episode equality (benchmarks/compare_episodes.py; traces compared too). Run on an idle
# machine; about 5 minutes. Writes results/objectnav/eval_before_after.json. RULES clear_line:
# the exploit module's default rules instead, as `xgx eval` runs the agent today (about 11
# minutes), into results/objectnav/eval_before_after_clear_line.json.
#   benchmarks/eval_before_after.sh [BASE [RULES]]
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
BASE=${1:-0718692}
RULES=${2:-paper}
case "$RULES" in
  paper) OUT=results/objectnav/eval_before_after.json ;;
  clear_line) OUT=results/objectnav/eval_before_after_clear_line.json ;;
  *) echo "RULES: paper or clear_line" >&2; exit 2 ;;
esac
VAL=data/objectnav/val_g6_100x4.json.gz
[ -f "$VAL" ] || .venv/bin/xgx dataset make --split val --houses 100 --episodes-per-house 4 --out "$VAL"
tmp=$(mktemp -d)
trap 'git worktree remove --force "$tmp/base" >/dev/null 2>&1 || true; rm -rf "$tmp"' EXIT
git worktree add --detach "$tmp/base" "$BASE" >/dev/null 2>&1
ARGS=(eval --agent policy --agent-option checkpoint="$PWD/results/objectnav/xgx_cpu.pt" exploit=true
  exploit_rules="$RULES" --dataset "$PWD/$VAL" --episodes 400 --camera 128 --no-progress --json --trace
  --jobs 2 --overwrite)
(cd "$tmp/base" && PYTHONPATH="$tmp/base/src" "$OLDPWD/.venv/bin/python" -m xgx.cli "${ARGS[@]}" \
  --out-dir "$tmp/eval_base" > /dev/null)
.venv/bin/xgx "${ARGS[@]}" --out-dir "runs/eval/xgx_val400_head_$RULES" > /dev/null
.venv/bin/python - "$tmp/eval_base" "runs/eval/xgx_val400_head_$RULES" "$BASE" "$(git rev-parse --short HEAD)" \
  "$RULES" > "$OUT" <<'PY'
import json, subprocess, sys
base, head, base_rev, head_rev, rules = sys.argv[1:]
def summary(path):
    d = json.load(open(f"{path}/summary.json"))
    return {k: d[k] for k in ("episodes", "jobs", "seconds", "success", "success_ci95", "spl", "spl_ci95") if k in d}
same = subprocess.run([sys.executable, "benchmarks/compare_episodes.py", f"{base}/episodes.jsonl",
                       f"{head}/episodes.jsonl"], capture_output=True, text=True, check=True)
def records(path):
    return {r["episode_id"]: r for r in map(json.loads, open(f"{path}/episodes.jsonl"))}
a, b = records(base), records(head)
def rest(r):  # the record, its trace without the explorer's probabilities
    return {**r, "trace": {k: v for k, v in r.get("trace", {}).items() if k != "probs"}}
probs_diff = max((abs(x - y) for e in a if e in b
                  for pa, pb in zip(a[e].get("trace", {}).get("probs", []), b[e].get("trace", {}).get("probs", []))
                  for x, y in zip(pa, pb)), default=0.0)
but_probs = {"identical": a.keys() == b.keys() and all(rest(a[e]) == rest(b[e]) for e in a),
             "differing": sum(e in b and rest(a[e]) != rest(b[e]) for e in a),
             "probs_max_abs_difference": probs_diff,
             "why": "the traces hold the explorer's action probabilities: a policy step under ONNX Runtime "
                    "gives them within float rounding of eager PyTorch, not bit for bit"}
command = f"benchmarks/eval_before_after.sh {base_rev}" + ("" if rules == "paper" else f" {rules}")
print(json.dumps({"command": command, "base": base_rev, "head": head_rev, "exploit_rules": rules,
                  "base_eval": summary(base), "head_eval": summary(head),
                  "per_episode": json.loads(same.stdout),
                  "per_episode_but_the_explorer_probabilities": but_probs}, indent=1))
PY
cat "$OUT"
