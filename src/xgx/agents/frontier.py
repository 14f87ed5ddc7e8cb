"""Frontier-based exploration (the classical baseline and the imitation expert of issue 5).

`FrontierExplorer` builds a top-down map in the episode frame (see `xgx.exploit.camera`) from
depth, GPS and compass: obstacle cells from points in the obstacle height band, free cells along
each image column's ray up to the first obstacle (or the sensing range), and the cells the agent
has stood on. Frontier cells are free cells next to unknown ones; the explorer goes to the nearest
frontier (fast marching over cells not within the agent radius of an obstacle, unknown cells
optimistically traversable) with the exploit module's planner, and turns on the spot to look
around when it has no frontier to go to. It never calls STOP.

`frontier_expert(env)` wraps it in the composite agent with a long switch distance: it explores
until the goal category is seen (ground-truth semantics), then the exploit module drives to the
goal and stops ("goes to the nearest frontier until the goal is seen, then goes to it").
Distances in metres, angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from xgx.agents.composite import CompositeAgent, camera_of, tilt_of
from xgx.exploit.camera import PinholeCamera, agent_pose, agent_to_episode, backproject
from xgx.exploit.local_map import LocalMap
from xgx.exploit.module import ExploitConfig
from xgx.exploit.planner import MOVE_FORWARD, STOP, TURN_LEFT, PlannerConfig, plan
from xgx.exploit.switch import SwitchConfig


@dataclass
class FrontierConfig:
    """Frontier explorer parameters (metres)."""

    map_size_m: float = 40.0
    """side of the map, centred on the start (houses are at most ~20 m across)"""
    cell_m: float = 0.1
    """map resolution"""
    sensing_range_m: float = 3.2
    """free space is marked up to this distance along each ray"""
    obstacle_min_height_m: float = 0.1
    obstacle_max_height_m: float = 1.5
    rays: int = 64
    """image columns used to trace free space"""
    min_frontier_cells: int = 3
    """frontier cells with fewer frontier neighbours (3x3) are noise"""
    collision_min_move_m: float = 0.05
    """a move_forward that moved less than this hit something: mark it on the map"""
    collision_width_m: float = 0.4
    """width of the obstacle marked in front of the agent after a collision"""
    max_spin_steps: int = 12
    """turns in place before trying a forward step anyway"""


class FrontierExplorer:
    """Goes to the nearest frontier of its depth map; see the module docstring."""

    def __init__(
        self, camera: PinholeCamera, cfg: FrontierConfig | None = None, tilt_rad: float = 0.0
    ) -> None:
        self.camera = camera
        self.cfg = cfg or FrontierConfig()
        self.tilt_rad = tilt_rad
        self.planner = PlannerConfig(stop_distance_m=0.3, window_margin_m=1.0)
        self.map = LocalMap((0.0, 0.0), self.cfg.map_size_m, self.cfg.cell_m)
        self.free = np.zeros_like(self.map.obstacles)
        self._spin = 0
        self._last_pose: tuple[float, float, float] | None = None
        self._last_action: int | None = None

    def reset(self) -> None:
        self.map = LocalMap((0.0, 0.0), self.cfg.map_size_m, self.cfg.cell_m)
        self.free = np.zeros_like(self.map.obstacles)
        self._spin = 0
        self._last_pose = None
        self._last_action = None

    def observe(self, action: int) -> None:
        self._last_action = action

    def update_map(self, obs: dict[str, Any]) -> tuple[float, float, float]:
        cfg, cam = self.cfg, self.camera
        pose = agent_pose(obs["gps"], obs["compass"])
        last = self._last_pose
        if (
            self._last_action == MOVE_FORWARD
            and last is not None
            and math.dist(pose[:2], last[:2]) < cfg.collision_min_move_m
        ):
            self.map.mark_blocked_ahead(pose, self.planner.agent_radius_m, cfg.collision_width_m)
        self._last_pose = pose
        depth = np.asarray(obs["depth"], dtype=np.float64).reshape(cam.height, cam.width)
        stride = max(1, cam.width // 160)
        pts = backproject(depth, cam, self.tilt_rad, stride=stride)
        band = (pts[:, 2] >= cfg.obstacle_min_height_m) & (pts[:, 2] <= cfg.obstacle_max_height_m)
        near = np.hypot(pts[:, 0], pts[:, 1]) <= cfg.sensing_range_m + 1.0
        self.map.add_obstacles(agent_to_episode(pts[band & near, :2], pose))
        self._trace_free(depth, pose)
        ix, iy = self.map.to_cells(np.array([pose[:2]]))
        self.free[ix, iy] = True
        return pose

    def _trace_free(self, depth: np.ndarray, pose: tuple[float, float, float]) -> None:
        """Mark free cells along `rays` column rays up to the nearest obstacle point."""
        cfg, cam = self.cfg, self.camera
        cols = np.linspace(0, cam.width - 1, cfg.rays).astype(int)
        sub = np.zeros_like(depth, dtype=bool)
        sub[:, cols] = True
        pts = backproject(depth, cam, self.tilt_rad, mask=sub)
        v, u = np.nonzero(sub & np.isfinite(depth) & (depth > 0))
        band = (pts[:, 2] >= cfg.obstacle_min_height_m) & (pts[:, 2] <= cfg.obstacle_max_height_m)
        planar = np.hypot(pts[:, 0], pts[:, 1])
        for c in cols:
            in_col = u == c
            if not in_col.any():
                continue
            blocked = planar[in_col & band]
            reach = min(
                float(blocked.min()) - 0.15 if blocked.size else cfg.sensing_range_m,
                cfg.sensing_range_m,
            )
            if not blocked.size and not (in_col & ~band).any():
                continue
            angle = -math.atan((c + 0.5 - cam.cx) / cam.fx)  # left of the optical axis is positive
            r = np.arange(0.0, max(reach, 0.0), cfg.cell_m / 2)
            ray = np.stack([r * math.cos(angle), r * math.sin(angle)], axis=1)
            ix, iy = self.map.to_cells(agent_to_episode(ray, pose))
            self.free[ix, iy] = True

    def frontier(self) -> np.ndarray:
        """(n, n) bool: free, not an obstacle, with an unknown 4-neighbour; small clusters dropped."""
        known = self.free | self.map.obstacles
        unknown = ~known
        nb = np.zeros_like(unknown)
        nb[1:] |= unknown[:-1]
        nb[:-1] |= unknown[1:]
        nb[:, 1:] |= unknown[:, :-1]
        nb[:, :-1] |= unknown[:, 1:]
        f = self.free & ~self.map.obstacles & nb
        if self.cfg.min_frontier_cells > 1:
            from scipy import ndimage

            count = ndimage.convolve(f.astype(np.int32), np.ones((3, 3), np.int32), mode="constant")
            f &= count >= self.cfg.min_frontier_cells
        return f

    def act(self, obs: dict[str, Any]) -> int:
        pose = self.update_map(obs)
        self.map.goal = self.frontier()
        result = plan(self.map, pose[:2], pose[2], self.planner)
        if result.action in (None, STOP) or self._spin >= self.cfg.max_spin_steps:
            if self._spin >= self.cfg.max_spin_steps:
                self._spin = 0
                return MOVE_FORWARD
            self._spin += 1
            return TURN_LEFT
        if result.action == MOVE_FORWARD:
            self._spin = 0
        return int(result.action)


def frontier_expert(env: Any, delta_m: float = 5.0) -> CompositeAgent:
    """`--agent frontier`: frontier exploration until the goal is seen within `delta_m`, then
    the exploit module (ground-truth semantics)."""
    camera = camera_of(env)
    tilt = tilt_of(env)
    switch = SwitchConfig(delta_m=delta_m, exit_delta_m=delta_m + 0.5)
    exploit = ExploitConfig(map_size_m=2 * delta_m + 4.0, max_depth_m=delta_m + 1.0)
    explorer = FrontierExplorer(camera, tilt_rad=tilt.initial_rad)
    return CompositeAgent(explorer, camera, switch, exploit, tilt=tilt)
