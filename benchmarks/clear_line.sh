#!/usr/bin/env bash
# The exploit module's clear-line STOP rule (`--agent-option exploit_rules=clear_line`,
# xgx.exploit.planner: no STOP, and no goal region, where a wall stands between the agent and
# the goal it sees; the module's default since this study), against the rules before it ('range',
# the defaults until then), on the last-mile starts. From the repo
# root, 2 CPU cores; whole episodes: `benchmarks/stop_owner.sh clear-line [val|test]` (Table 2's
# rows with an exploit module and their references, results/objectnav/stop_owner/).
#   benchmarks/clear_line.sh lastmile  # the 500 last-mile val starts of benchmarks/exploit_lastmile.sh
#                                      # (640x480), range and clear-line rules (~2 min each)
#   benchmarks/clear_line.sh speed     # the module's time per exploit step under both rule sets,
#                                      # back to back under the same load (xgx bench exploit, 30 starts)
# Results: results/objectnav/clear_line/lastmile_{range,clear_line}.json and
# results/objectnav/clear_line/bench_exploit_{range,clear_line}.json (each names its command; the
# range files, made before the rules had that name, name them exploit_rules=default).
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
OUT=results/objectnav/clear_line
LASTMILE=data/objectnav/val_lastmile_g6_500.json.gz
mkdir -p "$OUT"

lastmile() {
  [ -f "$LASTMILE" ] || $XGX dataset make --split val --rules.last-mile --houses 100 \
    --episodes-per-house 5 --out "$LASTMILE"
  for rules in range clear_line; do
    $XGX eval --agent exploit_lastmile --agent-option exploit_rules=$rules --dataset "$LASTMILE" \
      --episodes 500 --camera paper --json --no-progress --overwrite \
      --out-dir "runs/eval/clear_line_lastmile_$rules" >"$OUT/lastmile_$rules.json"
  done
}

speed() {
  for rules in range clear_line; do
    $XGX bench exploit --episodes 30 --json --exploit-rules $rules >"$OUT/bench_exploit_$rules.json"
  done
}

case "${1:-}" in
  lastmile) lastmile ;;
  speed) speed ;;
  *) sed -n 2,12p "$0"; exit 2 ;;
esac
