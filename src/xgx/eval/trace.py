"""Per-step traces of evaluated ObjectNav episodes, and the per-episode facts the failure
classifier (`xgx.eval.failures`) and the episode viewer (`xgx.eval.viewer.replay`) read from them.

A trace holds, for every observation t = 0..T (T = number of actions):
- `pose`: the agent's (x_m, y_m, yaw_rad, tilt_rad) in the house frame (x east, y north, yaw
  counter-clockwise from east, tilt positive up), enough to re-render the exact frame;
- `gt_goal_fraction` and `gt_goal_distance_m`: the goal category's share of the ground-truth
  semantic image and its distance (the 1st percentile of its z-depths, as the phase switch
  measures it; inf when not in view);
and for every action t = 0..T-1:
- `action` (ids as `xgx.envs.objectnav.navigation.ACTION_NAMES`);
- `phase` ('explore', 'exploit' or 'fallback'; 'explore' for agents without a switch);
- `perceived_goal_distance_m`: the distance the agent's own switch measured (its segmenter's
  mask; inf when it saw no goal, absent for agents without a switch);
- `exploit_goal_distance_m`: on exploit-phase steps, the exploit planner's distance from the
  agent to the nearest goal point of its local map (what its STOP rule compares with the stop
  distance); inf on other steps, absent for agents without an exploit module;
- `probs`: the explorer's action distribution, when it is a policy (6 floats per step).

The facts (`episode_facts`) are a handful of scalars added to every evaluation record:
whether and how near the goal was ever in view by ground truth, whether the agent perceived it,
how much of the path revisited places already visited, and, where the agent called STOP, how
far the nearest goal instance and the nearest object of another ObjectNav category were.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xgx.exploit.switch import SwitchConfig, goal_sighting

GT_SEEN_FRACTION = 0.001
"""the goal counts as in view by ground truth from this share of the image (16 px at 128x128)"""
REVISIT_CELL_M = 0.5
"""cell size of the revisit statistic (metres)"""
STOP_NEAR_M = 1.1
"""an object within this distance of the agent's centre (to its footprint) is 'where it stopped':
view points lie within 1.0 m of a goal object, and STOP counts within 0.1 m of one"""


@dataclass
class EpisodeTrace:
    """What `Tracer` collected over one episode (see the module docstring)."""

    pose: list[tuple[float, float, float, float]] = field(default_factory=list)
    gt_goal_fraction: list[float] = field(default_factory=list)
    gt_goal_distance_m: list[float] = field(default_factory=list)
    action: list[int] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    perceived_goal_distance_m: list[float] = field(default_factory=list)
    exploit_goal_distance_m: list[float] = field(default_factory=list)
    probs: list[list[float]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """Lists, rounded but for the poses (JSON has no inf: distances out of view become
        null)."""

        def dist(xs: list[float]) -> list[float | None]:
            return [round(x, 3) if math.isfinite(x) else None for x in xs]

        out: dict[str, Any] = {
            "pose": [list(p) for p in self.pose],  # unrounded: replays re-render bit for bit
            "gt_goal_fraction": [round(f, 5) for f in self.gt_goal_fraction],
            "gt_goal_distance_m": dist(self.gt_goal_distance_m),
            "action": self.action,
            "phase": self.phase,
        }
        if self.perceived_goal_distance_m:
            out["perceived_goal_distance_m"] = dist(self.perceived_goal_distance_m)
        if self.exploit_goal_distance_m:
            out["exploit_goal_distance_m"] = dist(self.exploit_goal_distance_m)
        if self.probs:
            out["probs"] = [[round(p, 4) for p in row] for row in self.probs]
        return out

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> EpisodeTrace:
        def dist(xs: list[float | None]) -> list[float]:
            return [math.inf if x is None else float(x) for x in xs]

        return cls(
            pose=[(float(p[0]), float(p[1]), float(p[2]), float(p[3])) for p in d["pose"]],
            gt_goal_fraction=list(d["gt_goal_fraction"]),
            gt_goal_distance_m=dist(d["gt_goal_distance_m"]),
            action=list(d["action"]),
            phase=list(d["phase"]),
            perceived_goal_distance_m=dist(d.get("perceived_goal_distance_m", [])),
            exploit_goal_distance_m=dist(d.get("exploit_goal_distance_m", [])),
            probs=list(d.get("probs", [])),
        )


class Tracer:
    """Collects an `EpisodeTrace`: call `observe(env, obs)` after reset and after every step,
    `acted(agent, action)` after every `agent.act`."""

    def __init__(self) -> None:
        self.trace = EpisodeTrace()
        self._switch_cfg = SwitchConfig()

    def observe(self, env: Any, obs: dict[str, Any]) -> None:
        p = env.pose
        self.trace.pose.append((p.x_m, p.y_m, p.yaw_rad, p.tilt_rad))
        goal = int(np.asarray(obs["objectgoal"]).reshape(-1)[0])
        mask = np.asarray(obs["semantic"]) == goal
        s = goal_sighting(mask, obs["depth"], self._switch_cfg)
        self.trace.gt_goal_fraction.append(s.fraction)
        self.trace.gt_goal_distance_m.append(s.distance_m)

    def acted(self, agent: Any, action: int) -> None:
        t = self.trace
        t.action.append(int(action))
        log = getattr(agent, "log", None)  # the composite agent's phase log
        phases = getattr(log, "phases", None)
        t.phase.append(phases[-1] if phases else "explore")
        switch = getattr(agent, "switch", None)
        if switch is not None:
            t.perceived_goal_distance_m.append(float(switch.last.distance_m))
        exploit = getattr(agent, "exploit", None)
        if exploit is not None:
            planned = t.phase[-1] != "explore" and exploit.last is not None
            t.exploit_goal_distance_m.append(exploit.last.distance_m if planned else math.inf)
        explorer = getattr(agent, "explorer", agent)
        probs = getattr(explorer, "last_probs", None)
        if probs is not None:
            t.probs.append([float(x) for x in np.asarray(probs).reshape(-1)])


def revisit_fraction(poses: Sequence[tuple[float, ...]], cell_m: float = REVISIT_CELL_M) -> float:
    """Share of the moves that entered a cell already visited (turning in place is not a move;
    0 for a path that never returns, near 1 for one circling the same few cells)."""
    cells: list[tuple[int, int]] = []
    for p in poses:
        c = (math.floor(p[0] / cell_m), math.floor(p[1] / cell_m))
        if not cells or c != cells[-1]:
            cells.append(c)
    if len(cells) < 2:
        return 0.0
    seen = {cells[0]}
    back = 0
    for c in cells[1:]:
        back += c in seen
        seen.add(c)
    return back / (len(cells) - 1)


def nearest_distance(objects: Iterable[Any], x_m: float, y_m: float) -> float:
    """Footprint distance (metres) from (x, y) to the nearest of `objects`; inf if none."""
    return min((o.footprint.distance_to(x_m, y_m) for o in objects), default=math.inf)


def episode_facts(trace: EpisodeTrace, house: Any, goal_category: str) -> dict[str, Any]:
    """The scalars `xgx.eval.failures.classify` reads (see the module docstring)."""
    seen = [f >= GT_SEEN_FRACTION for f in trace.gt_goal_fraction]
    dists = [
        d for d, s in zip(trace.gt_goal_distance_m, seen, strict=True) if s and math.isfinite(d)
    ]
    facts: dict[str, Any] = {
        "gt_goal_seen": any(seen),
        "gt_goal_min_distance_m": min(dists) if dists else None,
        "revisit_fraction": revisit_fraction(trace.pose),
        "called_stop": bool(trace.action) and trace.action[-1] == 0,
    }
    if trace.perceived_goal_distance_m:
        facts["perceived_goal_seen"] = any(
            math.isfinite(d) for d in trace.perceived_goal_distance_m
        )
    if facts["called_stop"]:
        x, y = trace.pose[-1][0], trace.pose[-1][1]
        others = [o for o in house.objects if o.category not in (None, goal_category)]
        nearest_other = min(others, key=lambda o: o.footprint.distance_to(x, y), default=None)
        goal_d = nearest_distance(house.objects_of(goal_category), x, y)
        facts["stop_goal_distance_m"] = round(goal_d, 3) if math.isfinite(goal_d) else None
        if nearest_other is not None:
            facts["stop_other_category"] = nearest_other.category
            facts["stop_other_distance_m"] = round(nearest_other.footprint.distance_to(x, y), 3)
    return facts
