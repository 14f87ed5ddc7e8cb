"""Failure reasons of an evaluated episode, from its record (metrics + the agent's episode info).

Rules, first match wins (a record without composite-agent fields is classified from the metrics
alone):
- `success`: the episode succeeded;
- `never_switched`: the phase switch never fired (goal never seen near enough, or not at all);
- `timeout`: the step limit ended the episode;
- `exploit_stopped_out_of_range`: the exploit module called STOP, but not within 0.1 m of a view
  point (the goal estimate was off, or a wall separates agent and goal);
- `lost_goal`: the explorer called STOP after the exploit phase ended (the module lost the goal or
  could not plan to it; for the last-mile agent: it gave up after a full turn);
- `explorer_stopped`: the explorer called STOP without ever exploiting;
- `other`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from typing import Any

MAX_STEPS = 500


def classify(record: dict[str, Any], max_steps: int = MAX_STEPS) -> str:
    if record.get("success"):
        return "success"
    switched = record.get("switched")
    if switched is False:
        return "never_switched"
    if int(record.get("num_steps", 0)) >= max_steps:
        return "timeout"
    stopped_by = record.get("stopped_by")
    if stopped_by == "exploit":
        return "exploit_stopped_out_of_range"
    if stopped_by in ("explore", "fallback"):
        return "lost_goal" if switched else "explorer_stopped"
    return "other"


def breakdown(records: Iterable[dict[str, Any]], max_steps: int = MAX_STEPS) -> dict[str, int]:
    """Counts of failure reasons (successes excluded)."""
    counts = Counter(classify(r, max_steps) for r in records)
    counts.pop("success", None)
    return dict(sorted(counts.items(), key=lambda kv: -kv[1]))
