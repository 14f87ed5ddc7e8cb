"""Shortest-path follower: the privileged expert and the oracle behind SCov.

It reads the environment's navigation grid, the geodesic field to the goal's view points and
the agent's pose (`ObjectNavEnv`'s privileged state), never the images. At the first step of an
episode an A* search over sequences of forward moves on the 12 headings (30 degrees apart,
collision-checked like the environment's moves; cost = number of moves, heuristic = geodesic
distance / step) plans the fewest moves into the stop radius; the follower turns to each planned
heading and moves. If the search exceeds its budget it falls back to greedy descent: turn to the
heading whose single move lowers the geodesic distance most, with a short A* when no single move
makes progress. Distances in metres, angles in radians.
"""

from __future__ import annotations

import heapq
import math
from typing import Any

import numpy as np

from xgx.envs.objectnav.navigation import NavGrid, Pose, step_pose
from xgx.task.spec import MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT, Motion, wrap_angle

N_HEADINGS = 12
FINAL_APPROACH_M = 1.0
PLAN_EXPANSIONS = 20000  # about 0.1 s; longer searches fall back to greedy descent


def _forward_value(
    grid: NavGrid, field: np.ndarray, pose: Pose, yaw: float, motion: Motion
) -> tuple[float, Pose | None]:
    moved, collided = step_pose(
        grid, Pose(pose.x_m, pose.y_m, yaw, pose.tilt_rad), MOVE_FORWARD, motion
    )
    if collided:
        return math.inf, None
    return grid.sample(field, moved.x_m, moved.y_m), moved


def _turn_towards(pose: Pose, yaw: float) -> int:
    return TURN_LEFT if wrap_angle(yaw - pose.yaw_rad) > 0 else TURN_RIGHT


def local_plan(
    grid: NavGrid,
    field: np.ndarray,
    pose: Pose,
    motion: Motion,
    target_m: float,
    max_expansions: int = 4000,
) -> list[float] | None:
    """A* over forward moves on the 12-heading lattice until the field drops to `target_m`.

    Returns the absolute headings (radians) of the moves, or None if the search gives up. Cost is
    the number of moves; the heuristic field / step length is admissible.
    """
    step = 2 * math.pi / N_HEADINGS
    start = (pose.x_m, pose.y_m)
    h0 = grid.sample(field, *start) / motion.forward_m
    frontier: list[tuple[float, int, tuple[float, float], int]] = [(h0, 0, start, 0)]
    parent: dict[tuple[int, int], tuple[tuple[int, int] | None, float]] = {}
    key0 = (round(start[0] * 100), round(start[1] * 100))
    parent[key0] = (None, 0.0)
    keys = {0: key0}
    counter = 1
    while frontier and counter < max_expansions:
        _, node, (x, y), g = heapq.heappop(frontier)
        key = keys[node]
        if grid.sample(field, x, y) <= target_m:
            plan = []
            while parent[key][0] is not None:
                prev, yaw = parent[key]
                plan.append(yaw)
                assert prev is not None
                key = prev
            return plan[::-1]
        for k in range(N_HEADINGS):
            yaw = wrap_angle(pose.yaw_rad + k * step)
            nx, ny = x + motion.forward_m * math.cos(yaw), y + motion.forward_m * math.sin(yaw)
            nkey = (round(nx * 100), round(ny * 100))
            if nkey in parent or not grid.segment_free(x, y, nx, ny):
                continue
            value = grid.sample(field, nx, ny)
            if not math.isfinite(value):
                continue
            parent[nkey] = (key, yaw)
            keys[counter] = nkey
            heapq.heappush(frontier, (g + 1 + value / motion.forward_m, counter, (nx, ny), g + 1))
            counter += 1
    return None


class ShortestPathFollower:
    """Stateful follower: an A* plan of moves, else greedy descent of the geodesic field.

    A chosen heading is kept until its move is made, so turning never oscillates between ties.
    """

    def __init__(self, motion: Motion, stop_distance_m: float) -> None:
        self.motion = motion
        self.stop_distance_m = stop_distance_m
        self.plan: list[float] = []
        self.searches = 0
        self._planned = False

    def reset(self) -> None:
        self.plan = []
        self._planned = False

    def act(self, grid: NavGrid, field: np.ndarray, pose: Pose) -> int:
        here = grid.sample(field, pose.x_m, pose.y_m)
        if here <= self.stop_distance_m:
            return STOP
        if not self.plan and not self._planned:  # once per episode: the whole way, if affordable
            self._planned = True
            self.plan = (
                local_plan(grid, field, pose, self.motion, self.stop_distance_m, PLAN_EXPANSIONS)
                or []
            )
        if not self.plan:
            self.plan = self._choose(grid, field, pose, here)
            if not self.plan:
                return TURN_LEFT  # boxed in: nothing reachable improves (cannot happen on a connected grid)
        yaw = self.plan[0]
        if abs(wrap_angle(yaw - pose.yaw_rad)) < 1e-3:
            self.plan.pop(0)
            return MOVE_FORWARD
        return _turn_towards(pose, yaw)

    def _choose(self, grid: NavGrid, field: np.ndarray, pose: Pose, here: float) -> list[float]:
        if here <= FINAL_APPROACH_M:  # the last metre: fewest moves into the stop radius
            plan = local_plan(
                grid, field, pose, self.motion, self.stop_distance_m, max_expansions=1500
            )
            if plan:
                return plan
        step = 2 * math.pi / N_HEADINGS
        best_value, best_yaw, best_turns = here - 1e-6, None, N_HEADINGS
        for k in range(N_HEADINGS):
            yaw = wrap_angle(pose.yaw_rad + k * step)
            value, _ = _forward_value(grid, field, pose, yaw, self.motion)
            turns = min(k, N_HEADINGS - k)
            # strictly better, or as good with fewer turns (ties broken the same way every time)
            if value < best_value - 1e-9 or (
                value <= best_value + 1e-9 and best_yaw is not None and turns < best_turns
            ):
                best_value, best_yaw, best_turns = value, yaw, turns
        if best_yaw is not None:
            return [best_yaw]
        self.searches += 1
        plan = local_plan(grid, field, pose, self.motion, max(self.stop_distance_m, here - 0.5))
        return plan or []


class ShortestPathAgent:
    """Follows the geodesic to the goal using the environment's privileged state."""

    def __init__(self, env: Any) -> None:
        self.env = env.unwrapped
        self.follower = ShortestPathFollower(self.env.motion, self.env.success_distance_m)

    def reset(self) -> None:
        self.follower.reset()

    def act(self, obs: dict[str, np.ndarray]) -> int:
        e = self.env
        return self.follower.act(e.grid, e.goal_field, e.pose)


def oracle_poses(
    grid: NavGrid,
    field: np.ndarray,
    start: Pose,
    motion: Motion,
    stop_distance_m: float,
    max_steps: int,
) -> tuple[list[tuple[float, float, float]], bool, float]:
    """Roll the follower out on the grid alone (no rendering): poses, success, path length."""
    follower = ShortestPathFollower(motion, stop_distance_m)
    pose, poses, length = start, [(start.x_m, start.y_m, start.yaw_rad)], 0.0
    for _ in range(max_steps):
        action = follower.act(grid, field, pose)
        if action == STOP:
            return poses, True, length
        new, _ = step_pose(grid, pose, action, motion)
        length += math.hypot(new.x_m - pose.x_m, new.y_m - pose.y_m)
        pose = new
        poses.append((pose.x_m, pose.y_m, pose.yaw_rad))
    return poses, False, length
