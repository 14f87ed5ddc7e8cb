"""Frontier explorer pieces on synthetic frames: free-space rays stop short of a wall, and
frontier cells next to the agent count as reached."""

from __future__ import annotations

import math

import numpy as np

from xgx.agents.frontier import FrontierExplorer
from xgx.exploit.camera import PinholeCamera


def wall_depth(cam: PinholeCamera, distance_m: float) -> np.ndarray:
    """z-depth of a wall facing the camera at `distance_m`, floor below it (tilt 0)."""
    v = (np.arange(cam.height) + 0.5 - cam.cy) / cam.fy  # down is positive
    depth = np.full((cam.height, cam.width), distance_m)
    floor = np.where(v > 1e-6, cam.height_m / np.maximum(v, 1e-6), np.inf)
    return np.minimum(depth, floor[:, None])[..., None].astype(np.float32)


def test_free_space_stops_short_of_a_wall() -> None:
    cam = PinholeCamera(64, 64, math.radians(79.0), 0.88)
    explorer = FrontierExplorer(cam)
    obs = {"depth": wall_depth(cam, 2.0), "gps": np.zeros(2), "compass": np.zeros(1)}
    explorer.update_map(obs)
    m = explorer.map
    ix, iy = np.nonzero(explorer.free)
    xy = m.cell_center(ix, iy)
    assert xy[:, 0].max() <= 2.0 - 0.15 + m.cell_m  # rays end 0.15 m before the wall
    assert xy[:, 0].max() >= 1.7  # ...and reach it
    far = np.hypot(xy[:, 0], xy[:, 1]) > 0.5  # (cells at the agent are not in any direction)
    bearing = np.abs(np.arctan2(xy[far, 1], xy[far, 0]))
    assert (bearing <= math.radians(39.5 + 6)).all()  # inside the field of view (+ a cell)
    ox, oy = np.nonzero(m.obstacles)
    assert np.allclose(m.cell_center(ox, oy)[:, 0], 2.0, atol=0.1)  # the wall, nothing else


def test_frontier_cells_near_the_agent_are_reached() -> None:
    cam = PinholeCamera(64, 64, math.radians(79.0), 0.88)
    explorer = FrontierExplorer(cam)
    obs = {"depth": wall_depth(cam, 3.0), "gps": np.zeros(2), "compass": np.zeros(1)}
    explorer.update_map(obs)
    m = explorer.map
    fx, fy = np.nonzero(explorer.frontier())
    d = np.hypot(*m.cell_center(fx, fy).T)
    assert d.size and d.min() > explorer.cfg.reached_radius_m - m.cell_m
    explorer.reached[:] = False  # without the rule, the cells beside the agent are frontier
    fx, fy = np.nonzero(explorer.frontier())
    assert np.hypot(*m.cell_center(fx, fy).T).min() < 0.5


def test_stale_frontier_cells_are_dropped() -> None:
    """`stale_steps`: frontier cells within `stale_radius_m` of the agent for that many steps
    become reached; farther ones stay; off (0), `act` counts nothing."""
    from xgx.agents.frontier import FrontierConfig

    cam = PinholeCamera(64, 64, math.radians(79.0), 0.88)
    explorer = FrontierExplorer(cam, FrontierConfig(stale_steps=3, stale_radius_m=2.0))
    obs = {"depth": wall_depth(cam, 3.0), "gps": np.zeros(2), "compass": np.zeros(1)}
    pose = explorer.update_map(obs)
    m = explorer.map
    fx, fy = np.nonzero(explorer.frontier())
    d = np.hypot(*m.cell_center(fx, fy).T)
    assert (d <= 2.0).any() and (d > 2.0).any()
    for _ in range(2):
        explorer.age_frontier(pose)
    assert explorer.frontier()[fx, fy].all()  # two steps near: still frontier
    explorer.age_frontier(pose)
    left = explorer.frontier()[fx, fy]
    # (cells just beyond 2 m may lose the neighbours `min_frontier_cells` counts)
    assert not left[d <= 2.0].any() and left[d > 2.0 + 2 * m.cell_m].all()
    default = FrontierExplorer(cam)
    default.act(obs)
    assert not default.near_steps.any()
    default.reset()
    assert not default.near_steps.any()
