#!/usr/bin/env bash
# Robustness of XGX's parts to sensor and actuation noise and to the robot (issue 19 item 3),
# from the repo root on 2 CPU cores. Every evaluation resumes (`xgx eval --resume` into
# runs/eval/robustness_AGENT_CONDITION): rerun a stage to continue where it stopped; a finished
# row only rewrites its summary. Results: results/objectnav/robustness/.
#   benchmarks/robustness.sh [--episodes N] [--lastmile N] [--jobs N] STAGE
#     --episodes N   whole val episodes per row (default 200: intervals of about +-0.07)
#     --lastmile N   last-mile val starts per row of the exploit module (default 500)
#     --jobs N       worker processes of each evaluation (default 2)
#   data       the other embodiments' episode files (last-mile starts and whole episodes)
#   estimate   times a few episodes of each agent (runs/eval/robustness_estimate/) and the
#              episode files, and prints every stage's estimated wall time at these counts
#   exploit    the exploit module on last-mile starts (the module's defaults, as
#              benchmarks/exploit_lastmile.sh; with axes_chord_samples=8, the axes estimate
#              that survives disparity rounding; and `robust`: that and goal_erode_px=1, goal
#              cells without the mask's outline, whose depth may come from the surface beside),
#              every condition, and at `low` one component at a time (which one costs the
#              issue's 0.90)
#   frontier   frontier exploration on whole episodes (the benchmark's rules), every condition
#   xgx        the shipped XGX agent (results/objectnav/xgx_cpu.pt, the benchmark's rules);
#              and with the `robust` module under the depth-noise conditions
#   row AGENT [CONDITION...]  those rows of one agent (e.g. `row frontier none low`)
#   report     results/objectnav/robustness/{table.md,table.json,robustness.png}
#   all        data, exploit, frontier, xgx, report
# Conditions: each noise level with every component at it, one component at medium at a time,
# and each embodiment without noise (habitat's row is the `none` one). Agents that read no RGB
# (the exploit module and frontier, on ground-truth semantics) skip rgb=medium: with the noise
# streams drawn per component it is their `none` row (docs/noise.md, Seeding).
# Changing --episodes or --lastmile keeps the episodes recorded so far (resume extends or trims).
# Each finished row is kept in results/objectnav/robustness/rows.jsonl (committed with the
# table): on a fresh machine, without runs/eval, a stage skips the rows kept there with enough
# episodes and runs the others; the report reads the kept rows where runs/eval lacks them.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
XGX=.venv/bin/xgx
EPISODES=200
LASTMILE=500
JOBS=2
while [ $# -gt 1 ]; do
  case "$1" in
    --episodes) EPISODES=$2; shift 2 ;;
    --lastmile) LASTMILE=$2; shift 2 ;;
    --jobs) JOBS=$2; shift 2 ;;
    *) break ;;
  esac
done
OUT=results/objectnav/robustness
SHIPPED=results/objectnav/xgx_cpu.pt
NOISE_CONDITIONS="none low medium high depth=medium rgb=medium actuation=medium odometry=medium"
EMBODIMENT_CONDITIONS="stretch d435i"
LOW_PARTS="depth=low actuation=low odometry=low"  # the exploit module's rows only
NO_RGB_AGENTS="exploit exploit_chord8 exploit_robust frontier"
ROBUST="axes_chord_samples=8 goal_erode_px=1"  # the exploit module's options of the robust rows
XGX_ROBUST_CONDITIONS="none low medium high depth=medium"  # where depth noise is

lastmile_data() {  # embodiment -> episode file: the 500 last-mile val starts (2.5 m, goal in view)
  if [ "$1" = habitat ]; then echo data/objectnav/val_lastmile_g6_500.json.gz
  else echo "data/objectnav/val_lastmile_$1_g6_500.json.gz"; fi
}

whole_data() {  # embodiment -> episode file: the 400 val episodes of every table (100 houses x 4)
  if [ "$1" = habitat ]; then echo data/objectnav/val_g6_100x4.json.gz
  else echo "data/objectnav/val_$1_g6_100x4.json.gz"; fi
}

make_data() {  # embodiment
  local lm whole
  lm=$(lastmile_data "$1")
  whole=$(whole_data "$1")
  [ -f "$lm" ] || $XGX dataset make --split val --rules.last-mile --houses 100 --episodes-per-house 5 \
    --embodiment "$1" --out "$lm"
  [ -f "$whole" ] || $XGX dataset make --split val --houses 100 --episodes-per-house 4 \
    --embodiment "$1" --out "$whole"
}

data() {
  make_data habitat
  for e in $EMBODIMENT_CONDITIONS; do make_data "$e"; done
}

agent_args() {  # agent: its xgx eval arguments (agent, options, camera)
  case "$1" in
    exploit) echo "--agent exploit_lastmile --camera paper" ;;
    exploit_chord8) echo "--agent exploit_lastmile --agent-option axes_chord_samples=8 --camera paper" ;;
    exploit_robust) echo "--agent exploit_lastmile --agent-option $ROBUST --camera paper" ;;
    frontier) echo "--agent frontier --agent-option exploit_rules=paper --camera 128" ;;
    xgx) echo "--agent policy --agent-option checkpoint=$SHIPPED exploit=true exploit_rules=paper --camera 128" ;;
    xgx_robust) echo "--agent policy --agent-option checkpoint=$SHIPPED exploit=true exploit_rules=paper $ROBUST --camera 128" ;;
  esac
}

slug() { echo "${1//=/_}"; }  # depth=medium -> depth_medium

ev() {  # agent condition episodes out_dir [extra xgx eval flags]: one row
  local agent=$1 cond=$2 n=$3 dir=$4 noise=none embodiment=habitat data
  shift 4
  case " $EMBODIMENT_CONDITIONS " in
    *" $cond "*) embodiment=$cond ;;
    *) noise=$cond ;;
  esac
  case "$agent" in
    exploit*) data=$(lastmile_data "$embodiment") ;;
    *) data=$(whole_data "$embodiment") ;;
  esac
  make_data "$embodiment"
  [ -z "${SAMPLE_EVERY:-}" ] || data=$(spread "$data" "$SAMPLE_EVERY")
  # shellcheck disable=SC2046  # agent_args is a word list
  $XGX eval $(agent_args "$agent") --dataset "$data" --episodes "$n" --noise "$noise" \
    --embodiment "$embodiment" --jobs "$JOBS" --no-progress --json --out-dir "$dir" "$@" >/dev/null
}

rows() {  # agent [condition...]: those of the agent's rows (default: every condition)
  local agent=$1 n=$EPISODES conditions="$NOISE_CONDITIONS $EMBODIMENT_CONDITIONS"
  case "$agent" in
    exploit*) n=$LASTMILE conditions="$conditions $LOW_PARTS" ;;
    xgx_robust) conditions=$XGX_ROBUST_CONDITIONS ;;
  esac
  shift
  [ $# -eq 0 ] || conditions="$*"
  set -- "$agent"
  for cond in $conditions; do
    if [ "$cond" = rgb=medium ] && [[ " $NO_RGB_AGENTS " == *" $1 "* ]]; then continue; fi
    if [ ! -d "runs/eval/robustness_$1_$(slug "$cond")" ] && kept "$1" "$cond" "$n"; then
      continue  # finished on an earlier machine: its row is in $OUT/rows.jsonl
    fi
    ev "$1" "$cond" "$n" "runs/eval/robustness_$1_$(slug "$cond")" --resume
    .venv/bin/python benchmarks/robustness_report.py --runs runs/eval --out "$OUT" --keep "$1" "$cond"
  done
}

kept() {  # agent condition episodes: is a row of at least that many episodes in $OUT/rows.jsonl
  .venv/bin/python benchmarks/robustness_report.py --out "$OUT" --kept "$1" "$2" --episodes "$3"
}

spread() {  # file every: every EVERY-th episode of the file (many houses, not the first few)
  local out=runs/eval/robustness_estimate/$(basename "$1" .json.gz)_every$2.json.gz
  [ -f "$out" ] || .venv/bin/python -c 'import gzip, json, sys
d = json.load(gzip.open(sys.argv[1], "rt"))
d["episodes"] = d["episodes"][:: int(sys.argv[3])]
json.dump(d, gzip.open(sys.argv[2], "wt"))' "$1" "$out" "$2"
  echo "$out"
}

estimate() {
  # a few episodes of each agent, spread over its episode file, without noise and at `high`
  # (depth noise costs ~40 ms a step at 640x480), one process each; then the episode files of
  # one embodiment for 2 houses
  local dir=runs/eval/robustness_estimate t0
  mkdir -p "$dir"
  SAMPLE_EVERY=20 JOBS=1 ev exploit none 25 "$dir/exploit_none" --overwrite
  SAMPLE_EVERY=20 JOBS=1 ev exploit high 25 "$dir/exploit_high" --overwrite
  for agent in frontier xgx; do
    for cond in none high; do
      SAMPLE_EVERY=50 JOBS=1 ev "$agent" "$cond" 8 "$dir/${agent}_$cond" --overwrite
    done
  done
  t0=$(date +%s.%N)
  $XGX dataset make --split val --rules.last-mile --houses 2 --episodes-per-house 5 \
    --embodiment d435i --first-house 1000098 --out "$dir/lastmile_2houses.json.gz" >/dev/null
  $XGX dataset make --split val --houses 2 --episodes-per-house 4 --embodiment d435i \
    --first-house 1000098 --out "$dir/whole_2houses.json.gz" >/dev/null
  echo "{\"start\": $t0, \"end\": $(date +%s.%N)}" >"$dir/data.json"
  .venv/bin/python benchmarks/robustness_report.py --estimate "$dir" --episodes "$EPISODES" \
    --lastmile "$LASTMILE" --jobs "$JOBS" --missing-data "$(missing_data)"
}

missing_data() {  # how many of the other embodiments' episode files are still to make
  local k=0 e
  for e in $EMBODIMENT_CONDITIONS; do
    [ -f "$(lastmile_data "$e")" ] || k=$((k + 1))
    [ -f "$(whole_data "$e")" ] || k=$((k + 1))
  done
  echo "$k"
}

report() {  # -> $OUT/table.md, $OUT/table.json, $OUT/robustness.png
  .venv/bin/python benchmarks/robustness_report.py --runs runs/eval --out "$OUT"
}

case "${1:-}" in
  data) data ;;
  estimate) estimate ;;
  exploit) rows exploit; rows exploit_chord8; rows exploit_robust ;;
  frontier) rows frontier ;;
  xgx) rows xgx; rows xgx_robust ;;
  row) shift; rows "$@" ;;
  report) report ;;
  all) data; rows exploit; rows exploit_chord8; rows exploit_robust; rows frontier; rows xgx; rows xgx_robust; report ;;
  *) sed -n 2,32p "$0"; exit 2 ;;
esac
