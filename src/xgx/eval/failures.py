"""Why an evaluated ObjectNav episode failed, from its record: the env's metrics, the composite
agent's episode info (`switched`, `stopped_by`) and the trace facts (`xgx.eval.trace`).

The classes follow the paper's error analysis (appendix, "Failure Modes"), made automatic.
Rules, first match wins:
1. `success`.
2. `stopped_right_away`: the explorer (not the exploit module) called STOP within the first
   `RIGHT_AWAY_STEPS` steps (at most one turn in place around).
3. `stopped_at_wrong_object`: STOP (not a success) next to an object of another ObjectNav
   category (within `STOP_NEAR_M` of the agent, and no goal instance that close): a segmenter
   false positive, or the explorer stopping at the wrong thing. (Other furniture does not
   count: the houses are full of it, and stopping beside a table is no confusion.)
4. `recognition_error`: ground truth showed the goal within the switch distance `delta_m`, the
   agent's own perception never saw it (a learned segmenter's miss).
5. `exploit_stopped_out_of_range`: the exploit module called STOP, but not within the success
   distance of a view point (a wrong goal estimate, or a wall between agent and goal).
6. `exploit_no_stop`: the switch fired but the exploit module never called STOP (it lost the
   goal, could not plan to it, or ran out of steps, and the explorer did not recover).
7. `switching_error`: ground truth showed the goal, the switch never fired (never near enough,
   or the agent turned away); for an agent without a switch, the goal was seen but not reached.
8. `explored_in_loops`: the goal never in view, and more than `LOOP_FRACTION` of the moves
   returned to a place already visited (`trace.revisit_fraction`, 0.5 m cells).
9. `timeout`: the goal never in view, the step limit ended the episode.
10. `goal_never_seen`: the goal never in view, the agent called STOP elsewhere.
A record without trace facts (older evaluations) skips the rules that need them; one that
matches nothing is `other`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from typing import Any

from xgx.eval.trace import STOP_NEAR_M
from xgx.exploit.switch import SwitchConfig
from xgx.task.spec import MAX_STEPS

RIGHT_AWAY_STEPS = 12
LOOP_FRACTION = 0.5
DELTA_M = SwitchConfig().delta_m

CLASSES = (
    "stopped_right_away",
    "stopped_at_wrong_object",
    "recognition_error",
    "exploit_stopped_out_of_range",
    "exploit_no_stop",
    "switching_error",
    "explored_in_loops",
    "timeout",
    "goal_never_seen",
    "other",
)
"""failure classes in rule order"""


def classify(record: dict[str, Any], max_steps: int = MAX_STEPS, delta_m: float = DELTA_M) -> str:
    if record.get("success"):
        return "success"
    steps = int(record.get("num_steps", 0))
    timed_out = steps >= max_steps
    stopped = record.get("called_stop", not timed_out)
    by_exploit = record.get("stopped_by") == "exploit"
    if stopped and not by_exploit and steps <= RIGHT_AWAY_STEPS:
        return "stopped_right_away"
    other_d = record.get("stop_other_distance_m")
    goal_d = record.get("stop_goal_distance_m")
    if (
        stopped
        and other_d is not None
        and other_d <= STOP_NEAR_M
        and (goal_d is None or goal_d > STOP_NEAR_M)
    ):
        return "stopped_at_wrong_object"
    gt_seen = record.get("gt_goal_seen")
    gt_min = record.get("gt_goal_min_distance_m")
    gt_near = gt_seen and gt_min is not None and gt_min <= delta_m
    if gt_near and record.get("perceived_goal_seen") is False:
        return "recognition_error"
    switched = record.get("switched")
    if switched:
        return "exploit_stopped_out_of_range" if by_exploit else "exploit_no_stop"
    if gt_seen:
        return "switching_error"
    if gt_seen is None:  # no trace facts: what the metrics alone say
        return "timeout" if timed_out else "other"
    if float(record.get("revisit_fraction", 0.0)) > LOOP_FRACTION:
        return "explored_in_loops"
    return "timeout" if timed_out else "goal_never_seen"


def breakdown(records: Iterable[dict[str, Any]], max_steps: int = MAX_STEPS) -> dict[str, int]:
    """Counts of failure reasons (successes excluded), most frequent first."""
    counts = Counter(classify(r, max_steps) for r in records)
    counts.pop("success", None)
    return dict(sorted(counts.items(), key=lambda kv: -kv[1]))
