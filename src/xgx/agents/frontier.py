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
from scipy import ndimage

from xgx.agents.composite import CompositeAgent, camera_of, task_of, tilt_of
from xgx.exploit.camera import PinholeCamera, agent_pose, agent_to_episode, backproject
from xgx.exploit.handover import HandoverPreset, module_fields
from xgx.exploit.handover import handover as handover_configs
from xgx.exploit.local_map import LocalMap
from xgx.exploit.module import ExploitRules
from xgx.exploit.planner import PlannerConfig, geodesic_field, plan, traversable_window
from xgx.task.spec import MOVE_FORWARD, STOP, TURN_LEFT, TaskSpec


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
    reached_radius_m: float = 1.0
    """frontier cells that came this close to the agent are done: the camera cannot see the
    floor there (at 0.88 m with a 79 degree field of view it starts ~1.07 m ahead), so such a
    cell would stay a frontier forever and trap the agent"""
    stale_steps: int = 0
    """frontier cells still frontier after this many steps with the agent within
    `stale_radius_m` are done (0: off, the default): a frontier the camera never resolves (behind
    furniture, under a table) otherwise keeps the agent shuttling until the episode times out"""
    stale_radius_m: float = 2.0


class FrontierExplorer:
    """Goes to the nearest frontier of its depth map; see the module docstring."""

    def __init__(
        self,
        camera: PinholeCamera,
        cfg: FrontierConfig | None = None,
        tilt_rad: float = 0.0,
        task: TaskSpec | None = None,
    ) -> None:
        self.camera = camera
        self.cfg = cfg or FrontierConfig()
        self.tilt_rad = tilt_rad
        # its own planner to reach frontiers, with the rules it recorded the demonstrations
        # with (results/objectnav/il): the 50-degree cone, no dead-end STOP, a frontier reached
        # by distance alone (the clear-line rule is the exploit module's, for goals)
        self.planner = PlannerConfig(
            stop_distance_m=0.3,
            window_margin_m=1.0,
            forward_cone_rad=math.radians(50.0),
            dead_end_stop_m=0.0,
            stop_clear_line=False,
        )
        if task is not None:
            self.planner = self.planner.for_task(task)
        self.map = LocalMap((0.0, 0.0), self.cfg.map_size_m, self.cfg.cell_m)
        self.free = np.zeros_like(self.map.obstacles)
        self.reached = np.zeros_like(self.map.obstacles)
        self.near_steps = np.zeros(self.map.obstacles.shape, np.int32)
        self._spin = 0
        self._last_pose: tuple[float, float, float] | None = None
        self._last_action: int | None = None

    def reset(self) -> None:
        self.map = LocalMap((0.0, 0.0), self.cfg.map_size_m, self.cfg.cell_m)
        self.free = np.zeros_like(self.map.obstacles)
        self.reached = np.zeros_like(self.map.obstacles)
        self.near_steps = np.zeros(self.map.obstacles.shape, np.int32)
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
        self._mark_reached(pose)
        return pose

    def _mark_reached(self, pose: tuple[float, float, float]) -> None:
        r = self.cfg.reached_radius_m / self.cfg.cell_m
        ix, iy = self.map.to_cells(np.array([pose[:2]]))
        if ix.size == 0:
            return
        k = int(np.ceil(r))
        x0, y0 = max(ix[0] - k, 0), max(iy[0] - k, 0)
        x1, y1 = min(ix[0] + k + 1, self.map.n), min(iy[0] + k + 1, self.map.n)
        xs, ys = np.ogrid[x0:x1, y0:y1]
        self.reached[x0:x1, y0:y1] |= (xs - ix[0]) ** 2 + (ys - iy[0]) ** 2 <= r**2

    def _trace_free(self, depth: np.ndarray, pose: tuple[float, float, float]) -> None:
        """Mark free cells along `rays` column rays, each up to 0.15 m short of the nearest
        obstacle point of its column (or the sensing range); columns without valid depth are
        skipped. All rays at once: one (rays, samples) grid of points."""
        cfg, cam = self.cfg, self.camera
        cols = np.linspace(0, cam.width - 1, cfg.rays).astype(int)
        z = depth[:, cols]  # (H, R)
        valid = np.isfinite(z) & (z > 0)
        z = np.where(valid, z, 0.0)
        x_cam = (cols + 0.5 - cam.cx)[None, :] * z / cam.fx
        y_cam = (np.arange(cam.height) + 0.5 - cam.cy)[:, None] * z / cam.fy
        cos_t, sin_t = math.cos(self.tilt_rad), math.sin(self.tilt_rad)
        forward = z * cos_t + y_cam * sin_t
        up = cam.height_m + z * sin_t - y_cam * cos_t
        band = valid & (up >= cfg.obstacle_min_height_m) & (up <= cfg.obstacle_max_height_m)
        planar = np.where(band, np.hypot(forward, x_cam), np.inf)
        nearest = planar.min(axis=0)  # (R,), inf where the column has no obstacle point
        reach = np.minimum(nearest - 0.15, cfg.sensing_range_m)
        reach = np.where(valid.any(axis=0), reach, 0.0)
        angle = -np.arctan((cols + 0.5 - cam.cx) / cam.fx)  # left of the optical axis: positive
        r = np.arange(0.0, cfg.sensing_range_m, cfg.cell_m / 2)
        keep = r[None, :] < reach[:, None]  # (R, S)
        fwd = (r[None, :] * np.cos(angle)[:, None])[keep]
        left = (r[None, :] * np.sin(angle)[:, None])[keep]
        ix, iy = self.map.to_cells(agent_to_episode(np.stack([fwd, left], axis=1), pose))
        self.free[ix, iy] = True

    def frontier(self) -> np.ndarray:
        """(n, n) bool: free, not an obstacle, with an unknown 4-neighbour, not reached; small
        clusters dropped. Computed on the bounding box of the known cells (the rest of the map is unknown)."""
        known = self.free | self.map.obstacles
        out = np.zeros_like(known)
        rows, cols = np.nonzero(known.any(axis=1))[0], np.nonzero(known.any(axis=0))[0]
        if rows.size == 0:
            return out
        x0, x1 = max(rows[0] - 2, 0), min(rows[-1] + 3, known.shape[0])
        y0, y1 = max(cols[0] - 2, 0), min(cols[-1] + 3, known.shape[1])
        unknown = ~known[x0:x1, y0:y1]
        nb = np.zeros_like(unknown)
        nb[1:] |= unknown[:-1]
        nb[:-1] |= unknown[1:]
        nb[:, 1:] |= unknown[:, :-1]
        nb[:, :-1] |= unknown[:, 1:]
        f = self.free[x0:x1, y0:y1] & ~self.map.obstacles[x0:x1, y0:y1] & nb
        f &= ~self.reached[x0:x1, y0:y1]
        if self.cfg.min_frontier_cells > 1:
            count = ndimage.convolve(f.astype(np.int32), np.ones((3, 3), np.int32), mode="constant")
            f &= count >= self.cfg.min_frontier_cells
        out[x0:x1, y0:y1] = f
        return out

    def goal_cells(self, pose: tuple[float, float, float]) -> np.ndarray:
        """(n, n) bool: the cells to plan to this step, all frontier cells (the planner goes to
        the nearest); a subclass may choose among them (`xgx.agents.room_prior`)."""
        return self.frontier()

    def age_frontier(self, pose: tuple[float, float, float]) -> None:
        """Count one more step for the frontier cells within `stale_radius_m` of the agent and
        mark those at `stale_steps` reached (`FrontierConfig.stale_steps`)."""
        fx, fy = np.nonzero(self.frontier())
        xy = self.map.cell_center(fx, fy)
        near = np.hypot(xy[:, 0] - pose[0], xy[:, 1] - pose[1]) <= self.cfg.stale_radius_m
        self.near_steps[fx[near], fy[near]] += 1
        stale = self.near_steps[fx, fy] >= self.cfg.stale_steps
        self.reached[fx[stale], fy[stale]] = True

    def act(self, obs: dict[str, Any]) -> int:
        pose = self.update_map(obs)
        if self.cfg.stale_steps > 0:
            self.age_frontier(pose)
        self.map.goal = self.goal_cells(pose)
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


def frontier_expert(
    env: Any,
    delta_m: float | None = None,
    exploit_rules: ExploitRules = "default",
    handover: HandoverPreset = "frontier",
    goal_erode_px: int | None = None,
    axes_chord_samples: int | None = None,
    stale_steps: int = 0,
) -> CompositeAgent:
    """`--agent frontier`: frontier exploration until the goal is seen within `delta_m`, then
    the exploit module (ground-truth semantics; `exploit_rules` 'default', 'paper' or
    'clear_line', see `xgx.exploit.module.exploit_config`). `handover` (`xgx.exploit.handover`):
    'frontier' (goal range <= 5 m, as the demonstrations of results/objectnav/il were recorded)
    or 'xgx' (the paper's z-depth <= 2.5 m and the module's default map); `delta_m` replaces its
    distance. `goal_erode_px` and `axes_chord_samples` set the exploit module's
    (`ExploitConfig`; None: the rules'). `stale_steps` > 0 drops the frontiers the agent
    stays near that long without resolving them (`FrontierConfig.stale_steps`)."""
    camera = camera_of(env)
    tilt = tilt_of(env)
    fields = module_fields(goal_erode_px=goal_erode_px, axes_chord_samples=axes_chord_samples)
    switch, exploit = handover_configs(handover, exploit_rules, delta_m, **fields)
    task = task_of(env)
    cfg = FrontierConfig(stale_steps=stale_steps)
    explorer = FrontierExplorer(camera, cfg, tilt_rad=tilt.initial_rad, task=task)
    agent = CompositeAgent(explorer, camera, switch, exploit, tilt=tilt, task=task)
    agent.handover = handover
    agent.handover_distance = {
        "delta_m": switch.delta_m,
        "from": "preset" if delta_m is None else "option",
    }
    return agent


class WeightedFrontierExplorer(FrontierExplorer):
    """`FrontierExplorer` going to the frontier cell of least geodesic distance +
    `weight_m * (1 - weight)` (`choose_frontier`), re-chosen at every step; a subclass gives
    the weights in [0, 1] (`frontier_weights`: `xgx.agents.room_prior`, `.object_prior`).
    Built from an explorer (`frontier_expert`'s), whose camera, map settings and planner it
    takes."""

    def __init__(self, base: FrontierExplorer, weight_m: float) -> None:
        super().__init__(base.camera, base.cfg, tilt_rad=base.tilt_rad)
        self.planner = base.planner
        self.weight_m = weight_m

    def frontier_weights(self, frontier: np.ndarray) -> np.ndarray:
        """(n, n) the weight of each `frontier` cell (other cells are not read)."""
        raise NotImplementedError

    def goal_cells(self, pose: tuple[float, float, float]) -> np.ndarray:
        frontier = self.frontier()
        if not frontier.any():
            return frontier
        distance = frontier_distances(self, frontier, pose)
        return choose_frontier(frontier, distance, self.frontier_weights(frontier), self.weight_m)


def choose_frontier(
    frontier: np.ndarray, distance_m: np.ndarray, weight: np.ndarray, weight_m: float
) -> np.ndarray:
    """The 8-connected cluster of `frontier` cells around the cell of least
    `distance_m + weight_m * (1 - weight)` (arrays over the map; `distance_m` inf where
    unreachable: if no cell is reachable, the cost uses the weight alone); empty in, empty out."""
    fx, fy = np.nonzero(frontier)
    if fx.size == 0:
        return frontier.copy()
    d = distance_m[fx, fy]
    penalty = weight_m * (1.0 - weight[fx, fy])
    cost = (d if np.isfinite(d).any() else 0.0) + penalty
    best = int(np.argmin(cost))
    labels, _ = ndimage.label(frontier, structure=np.ones((3, 3), bool))
    return labels == labels[fx[best], fy[best]]


def frontier_distances(
    explorer: FrontierExplorer, frontier: np.ndarray, pose: tuple[float, float, float]
) -> np.ndarray:
    """(n, n) geodesic metres from the agent (at `pose`, episode frame) over `explorer`'s map
    to each cell near a `frontier` cell (the least
    over its 7x7 neighbourhood: frontier cells often lie within an obstacle's inflation),
    over cells not within the agent radius of an obstacle; inf elsewhere."""
    m, cell = explorer.map, explorer.map.cell_m
    fx, fy = np.nonzero(frontier)
    ax, ay = (int(v) for v in np.floor((np.asarray(pose[:2]) - [m.x0, m.y0]) / cell))
    pad = 10
    x0, x1 = max(min(fx.min(), ax) - pad, 0), min(max(fx.max(), ax) + pad + 1, m.n)
    y0, y1 = max(min(fy.min(), ay) - pad, 0), min(max(fy.max(), ay) + pad + 1, m.n)
    free = traversable_window(m, (x0, x1, y0, y1), explorer.planner.agent_radius_m)
    r = int(math.ceil(explorer.planner.agent_radius_m / cell))
    lx, ly = ax - x0, ay - y0
    free[max(lx - r, 0) : lx + r + 1, max(ly - r, 0) : ly + r + 1] = True  # where it stands
    agent = np.zeros_like(free)
    agent[lx, ly] = True
    field = np.ma.filled(geodesic_field(free, agent, cell), np.inf)
    out = np.full(frontier.shape, np.inf)
    out[x0:x1, y0:y1] = ndimage.grey_erosion(field, size=(7, 7))
    return out
