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
- `phase` ('explore', 'exploit', 'fallback' or 'verify', `xgx.agents.composite`; 'explore' for
  agents without a switch);
- `perceived_goal_distance_m`: the distance the agent's own switch measured (its segmenter's
  mask; inf when it saw no goal, absent for agents without a switch);
- `exploit_goal_distance_m`: on exploit-phase steps, the exploit planner's distance from the
  agent to the nearest goal point of its local map (what its STOP rule compares with the stop
  distance); inf on other steps, absent for agents without an exploit module;
- `probs`: the explorer's action distribution, when it is a policy (6 floats per step).

The facts (`episode_facts`) are a handful of scalars added to every evaluation record:
whether and how near the goal was ever in view by ground truth, whether the agent
perceived it, how much of the path revisited places already visited, and, where the agent
called STOP, how far the nearest goal instance and the nearest object of another ObjectNav
category were. For what the explorer learned (issue 21; benchmarks/explorer_analysis.py) they
also say when the goal first came into view, the explorer's mean probability of STOP on its own
steps, and how the agent used the room prior. The houses put goal objects in rooms of typed
function (toilets in bathrooms, beds in bedrooms); the *goal rooms* of an episode are the rooms
whose rectangle holds the centre of a goal instance's footprint. The tracer takes them and their
share of the house's navigable area from the env's scene once, at the episode's first
observation (`GoalRooms`; not in the trace's JSON: the house and its grid give them back), and
the facts say when the agent first stood in one and what share of its steps before the goal came
into view it spent in them. An explorer that ignores the prior spends about the area share there
(somewhat less, in fact: entering a goal room tends to bring the goal into view, which ends the
count), so compare the share with a reference agent's as well as with the area.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from xgx.exploit.switch import SwitchConfig, goal_sighting
from xgx.task.spec import STOP

if TYPE_CHECKING:
    from xgx.envs.objectnav.house import House, Rect
    from xgx.envs.objectnav.navigation import NavGrid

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
    goal_rooms: GoalRooms | None = None
    """the episode's goal rooms (set by `Tracer` from an env with a scene; not serialised)"""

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


@dataclass(frozen=True)
class GoalRooms:
    """The rooms of a house that hold an instance of the episode's goal category."""

    rects: tuple[Rect, ...]
    """their rectangles (metres, house frame); a point is inside one when x0 <= x < x1 and
    y0 <= y < y1 (rooms tile the house, so every point lies in exactly one room)"""
    area_fraction: float
    """their share of the house's navigable area: navigable cells of the navigation grid whose
    centre lies in a goal room, over all navigable cells"""

    def inside(self, poses: Sequence[tuple[float, ...]]) -> np.ndarray:
        """bool (len(poses),): whether each pose's (x, y) lies in a goal room."""
        xy = np.asarray([(p[0], p[1]) for p in poses], dtype=np.float64).reshape(-1, 2)
        out = np.zeros(len(xy), bool)
        for r in self.rects:
            out |= (r.x0 <= xy[:, 0]) & (xy[:, 0] < r.x1) & (r.y0 <= xy[:, 1]) & (xy[:, 1] < r.y1)
        return out


def _in_rect(r: Rect, x: float, y: float) -> bool:
    return r.x0 <= x < r.x1 and r.y0 <= y < r.y1


def goal_rooms(house: House, grid: NavGrid, goal_category: str) -> GoalRooms:
    """The goal rooms of `house` (those holding a goal instance's footprint centre) and their
    share of `grid`'s navigable area."""
    rects = tuple(
        room.rect
        for room in house.rooms
        if any(_in_rect(room.rect, *o.footprint.center) for o in house.objects_of(goal_category))
    )
    xs, ys = grid.centers()
    cells = np.zeros(grid.shape, bool)
    for r in rects:  # the cells whose centre lies in the room: one block of rows and columns
        i0, i1 = np.searchsorted(ys, [r.y0, r.y1])
        j0, j1 = np.searchsorted(xs, [r.x0, r.x1])
        cells[i0:i1, j0:j1] = True
    total = int(grid.navigable.sum())
    inside = int(np.count_nonzero(cells & grid.navigable))
    return GoalRooms(rects, inside / total if total else 0.0)


class Tracer:
    """Collects an `EpisodeTrace`: call `observe(env, obs)` after reset and after every step,
    `acted(agent, action)` after every `agent.act`. One tracer per episode: the first
    observation also takes the goal rooms from the env's scene (when it has one)."""

    def __init__(self) -> None:
        self.trace = EpisodeTrace()
        self._switch_cfg = SwitchConfig()

    def observe(self, env: Any, obs: dict[str, Any]) -> None:
        if not self.trace.pose:
            scene, episode = getattr(env, "scene", None), getattr(env, "episode", None)
            if scene is not None and episode is not None:
                self.trace.goal_rooms = goal_rooms(scene.house, scene.grid, episode.object_category)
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


def first_seen_step(trace: EpisodeTrace) -> int | None:
    """Index t of the first observation in which ground truth showed the goal (at least
    `GT_SEEN_FRACTION` of the image; t = actions taken before it, 0 at the start); None if
    never."""
    return next((t for t, f in enumerate(trace.gt_goal_fraction) if f >= GT_SEEN_FRACTION), None)


def explore_stop_prob_mean(trace: EpisodeTrace) -> float | None:
    """Mean of the explorer's P(STOP) over the steps whose action was the explorer's (phase
    'explore' or 'fallback', not 'exploit' or 'verify'); None for an agent without action probabilities or
    an episode without such a step."""
    if not trace.probs or len(trace.probs) != len(trace.phase):
        return None
    p = [
        row[STOP]
        for row, ph in zip(trace.probs, trace.phase, strict=True)
        if ph not in ("exploit", "verify")
    ]
    return float(np.mean(p)) if p else None


def room_prior_facts(trace: EpisodeTrace, rooms: GoalRooms) -> dict[str, Any]:
    """`goal_room_first_entered_step`: the first observation index t whose pose lies in a goal
    room (0: the episode starts in one; None: never); `goal_room_step_fraction_before_seen`:
    of the actions taken before the goal was first in view (all of them if it never was), the
    share taken from a pose in a goal room (None when the goal was in view from the start);
    `goal_room_area_fraction`: `rooms.area_fraction`."""
    inside = rooms.inside(trace.pose)
    entered = np.flatnonzero(inside)
    seen = first_seen_step(trace)
    before = len(trace.action) if seen is None else seen  # poses 0..before-1 took an action
    return {
        "goal_room_first_entered_step": int(entered[0]) if entered.size else None,
        "goal_room_step_fraction_before_seen": (
            float(inside[:before].mean()) if before > 0 else None
        ),
        "goal_room_area_fraction": rooms.area_fraction,
    }


def nearest_distance(objects: Iterable[Any], x_m: float, y_m: float) -> float:
    """Footprint distance (metres) from (x, y) to the nearest of `objects`; inf if none."""
    return min((o.footprint.distance_to(x_m, y_m) for o in objects), default=math.inf)


def episode_facts(trace: EpisodeTrace, house: Any, goal_category: str) -> dict[str, Any]:
    """The scalars `xgx.eval.failures.classify` reads (see the module docstring), then
    `gt_goal_first_seen_step` (`first_seen_step`), the room-prior facts when the tracer had
    the goal rooms (`room_prior_facts`) and `explore_stop_prob_mean`."""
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
    facts["gt_goal_first_seen_step"] = first_seen_step(trace)
    if trace.goal_rooms is not None:
        facts.update(room_prior_facts(trace, trace.goal_rooms))
    facts["explore_stop_prob_mean"] = explore_stop_prob_mean(trace)
    return facts
