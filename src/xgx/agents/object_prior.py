"""Frontier exploration steered by the goal categories it has seen (issue 21).

The houses put categories in rooms by kind (toilets only in bathrooms, sofas only in living
rooms, `xgx.envs.objectnav.house.layout`), so objects seen hint at what a room is: a frontier
beside a bed is unlikely to lead to a toilet. `ObjectPriorExplorer` keeps, per ObjectNav
category, the map cells where the semantic observation showed it (back-projected with depth,
up to `max_range_m`). A frontier cell within `radius_m` of a seen object of category s gets the
weight `P(goal category in a room | s in that room)`, the least over such s; any other cell the
goal category's marginal over rooms. Both are counted over the train houses' rooms
(`cooccurrence_table`). It goes to the frontier cell of least geodesic distance +
`weight_m * (1 - weight)` (`xgx.agents.frontier.WeightedFrontierExplorer`), re-chosen at every step.

Unlike `xgx.agents.room_prior` (the privileged bounds), it reads only its observations: depth,
GPS, compass, the goal and the semantic image. That image is ground truth in simulation and a
segmenter's output on a robot. Distances in metres; map cells as in `xgx.agents.frontier`
(episode frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from xgx.agents.composite import CompositeAgent
from xgx.agents.frontier import FrontierExplorer, WeightedFrontierExplorer, frontier_expert
from xgx.envs.objectnav.dataset import SPLIT_SEEDS
from xgx.envs.objectnav.house import House, generate_house
from xgx.exploit.camera import agent_to_episode, backproject
from xgx.exploit.handover import HandoverPreset
from xgx.task.spec import NUM_CATEGORIES

PRIOR_HOUSES = 100
"""train houses the table counts (the train split's default houses, seeds 0..99)"""


@dataclass(frozen=True)
class Cooccurrence:
    """`given[s, g]`: P(category g in a room | category s in that room); `marginal[g]`: the
    fraction of all rooms holding g."""

    given: np.ndarray
    marginal: np.ndarray
    rooms: int


def count_cooccurrence(houses: list[House]) -> Cooccurrence:
    """`Cooccurrence` over the rooms of `houses` (a category never seen gives a row of 0)."""
    both = np.zeros((NUM_CATEGORIES, NUM_CATEGORIES))
    rooms = 0
    for house in houses:
        for room in house.rooms:
            rooms += 1
            held = sorted({o.category_id for o in house.objects if o.room == room.index} - {-1})
            both[np.ix_(held, held)] += 1
    has = np.diag(both).copy()
    return Cooccurrence(both / np.maximum(has[:, None], 1), has / max(rooms, 1), rooms)


@lru_cache(maxsize=1)
def cooccurrence_table(houses: int = PRIOR_HOUSES) -> Cooccurrence:
    """The table over the first `houses` train houses (about 1 s to generate them)."""
    first = SPLIT_SEEDS["train"]
    return count_cooccurrence([generate_house(first + k) for k in range(houses)])


@dataclass
class ObjectPriorConfig:
    radius_m: float = 2.5
    """a frontier cell this near a seen object takes that object's co-occurrence weight"""
    weight_m: float = 6.0
    """metres of path a frontier of weight 0 costs extra (as `xgx.agents.room_prior`'s)"""
    max_range_m: float = 6.0
    """semantic pixels farther than this (planar distance) are not mapped"""


class ObjectPriorExplorer(WeightedFrontierExplorer):
    """A frontier explorer choosing its frontier by the objects it has seen; see the module
    docstring."""

    def __init__(self, base: FrontierExplorer, cfg: ObjectPriorConfig | None = None) -> None:
        self.prior_cfg = cfg or ObjectPriorConfig()
        super().__init__(base, self.prior_cfg.weight_m)
        self.seen = np.zeros((NUM_CATEGORIES, *self.map.obstacles.shape), bool)
        self.goal: int | None = None

    def reset(self) -> None:
        super().reset()
        self.seen = np.zeros((NUM_CATEGORIES, *self.map.obstacles.shape), bool)
        self.goal = None

    def update_map(self, obs: dict[str, Any]) -> tuple[float, float, float]:
        pose = super().update_map(obs)
        self.goal = int(np.asarray(obs["objectgoal"]).reshape(-1)[0])
        self.map_objects(obs, pose)
        return pose

    def map_objects(self, obs: dict[str, Any], pose: tuple[float, float, float]) -> None:
        """Mark the cells under each category's pixels of `obs["semantic"]`."""
        cam = self.camera
        semantic = np.asarray(obs["semantic"]).reshape(cam.height, cam.width)
        present = np.unique(semantic[semantic >= 0])
        if present.size == 0:
            return
        depth = np.asarray(obs["depth"], dtype=np.float64).reshape(cam.height, cam.width)
        for c in present:
            pts = backproject(depth, cam, self.tilt_rad, mask=semantic == c)
            pts = pts[np.hypot(pts[:, 0], pts[:, 1]) <= self.prior_cfg.max_range_m]
            ix, iy = self.map.to_cells(agent_to_episode(pts[:, :2], pose))
            self.seen[int(c), ix, iy] = True

    def frontier_weights(self, frontier: np.ndarray) -> np.ndarray:
        """(n, n) the weight of each `frontier` cell (0 elsewhere); see the module docstring."""
        table = cooccurrence_table()
        goal = 0 if self.goal is None else self.goal
        fx, fy = np.nonzero(frontier)
        least = np.full(fx.size, np.inf)  # the least weight of the objects near each cell
        cells = np.stack([fx, fy], axis=1)
        radius = self.prior_cfg.radius_m / self.map.cell_m
        for c in range(NUM_CATEGORIES):
            if c == goal or not self.seen[c].any():
                continue
            tree = cKDTree(np.stack(np.nonzero(self.seen[c]), axis=1))
            d, _ = tree.query(cells, distance_upper_bound=radius)
            least = np.where(np.isfinite(d), np.minimum(least, table.given[c, goal]), least)
        out = np.zeros(frontier.shape)
        out[fx, fy] = np.where(np.isfinite(least), least, table.marginal[goal])
        return out


def frontier_object_prior(
    env: Any,
    radius_m: float = 2.5,
    weight_m: float = 6.0,
    delta_m: float | None = None,
    handover: HandoverPreset = "frontier",
    stale_steps: int = 0,
) -> CompositeAgent:
    """`--agent frontier_object_prior`: `--agent frontier` (its hand-over, exploit module and
    `stale_steps`) with the object-prior explorer; see the module docstring."""
    agent = frontier_expert(env, delta_m=delta_m, handover=handover, stale_steps=stale_steps)
    base = agent.explorer
    assert isinstance(base, FrontierExplorer)
    agent.explorer = ObjectPriorExplorer(base, ObjectPriorConfig(radius_m, weight_m))
    return agent
