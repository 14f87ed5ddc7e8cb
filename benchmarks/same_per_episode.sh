#!/usr/bin/env bash
# Issue 15: one committed evaluation per layer, re-run at this checkout and compared episode by
# episode with its committed records (benchmarks/compare_episodes.py):
#   oracle     xgx eval --agent shortest_path, 200 val episodes  vs results/objectnav/eval_shortest_path_val200_episodes.jsonl.gz
#   last mile  xgx eval --agent exploit_lastmile (range rules), 500 starts vs results/objectnav/exploit_lastmile_episodes.jsonl.gz
#   XGX row    the shipped agent, paper rules, 400 val episodes  vs results/objectnav/finetune/episodes_c_xgx.jsonl.gz
# (the XGX row's traces are not compared: newer code records one more per-step key). Since
# 44d92c4 a sampling agent draws each episode from its own stream, so the XGX row's samples (not
# its code path) differ from the committed ones: the committed same_per_episode.json was run at
# d7ac61f, the tree with every structure and reliability change and before that one. Writes
# results/objectnav/same_per_episode.json. About 10 minutes on 2 cores (XGX_JOBS=2 for the row).
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
R=results/objectnav
LASTMILE=data/objectnav/val_lastmile_g6_500.json.gz
VAL=data/objectnav/val_g6_100x4.json.gz
[ -f "$LASTMILE" ] || $XGX dataset make --split val --rules.last-mile --houses 100 --episodes-per-house 5 --out "$LASTMILE"
[ -f "$VAL" ] || $XGX dataset make --split val --houses 100 --episodes-per-house 4 --out "$VAL"
$XGX eval --agent shortest_path --split val --episodes 200 --json --no-progress \
  --overwrite --out-dir runs/eval/same_oracle > /dev/null
$XGX eval --agent exploit_lastmile --agent-option exploit_rules=range --dataset "$LASTMILE" \
  --episodes 500 --camera paper --json --no-progress \
  --overwrite --out-dir runs/eval/same_lastmile > /dev/null
$XGX eval --agent policy --agent-option checkpoint=$R/xgx_cpu.pt exploit=true exploit_rules=paper \
  --dataset "$VAL" --episodes 400 --camera 128 --no-progress --json --jobs "${XGX_JOBS:-1}" \
  --overwrite --out-dir runs/eval/same_xgx > /dev/null
cmp() { .venv/bin/python benchmarks/compare_episodes.py "$@"; }
{
  echo '{"command": "benchmarks/same_per_episode.sh", "commit": "'"$(git rev-parse --short HEAD)"'",'
  echo '"oracle":'; cmp $R/eval_shortest_path_val200_episodes.jsonl.gz runs/eval/same_oracle/episodes.jsonl; echo ','
  echo '"last_mile":'; cmp $R/exploit_lastmile_episodes.jsonl.gz runs/eval/same_lastmile/episodes.jsonl; echo ','
  echo '"xgx_row":'; cmp $R/finetune/episodes_c_xgx.jsonl.gz runs/eval/same_xgx/episodes.jsonl --ignore trace
  echo '}'
} | .venv/bin/python -c 'import json, sys; print(json.dumps(json.load(sys.stdin), indent=1))' > $R/same_per_episode.json
cat $R/same_per_episode.json
