"""Frontier exploration with a room prior: a bound on what room priors could add (issue 21).

A privileged diagnostic agent, like `shortest_path`: it reads the house's room layout and the
episode's start pose from the environment (`ObjectNavEnv.scene`, `.start_pose`, `.episode`),
which no deployable agent has. It answers "how much SPL would the frontier explorer gain if it
knew where the goal's category is likely to be?", the question under XGX's SPL gap to frontier.

The prior is `P(category | room kind)`: the fraction of rooms of each kind (bedroom,
bathroom, ...) that hold at least one object of the category, over the train split's houses
(`room_prior_table`). Every frontier cell gets the weight of a room; the explorer goes to the
frontier cell of least `geodesic distance + weight_m * (1 - weight)` (metres), then on to the
cluster of frontier cells around it, re-chosen at every step. Which room's weight a cell gets:

- `rooms="oracle"`: the kind of the room the cell lies in, seen or not (the upper bound: it
  knows what is behind a doorway before looking);
- `rooms="seen"`: the kind of a room only once the agent's map holds at least `seen_m2` of its
  free floor (a perfect room classifier of what the agent has seen); a cell in a room not yet
  seen, or outside every room, gets the category's marginal over rooms.

`weight_m=0` is nearest-frontier exploration through this code path (the check that the
selection itself costs nothing). Distances in metres; map cells as in `xgx.agents.frontier`
(episode frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from scipy import ndimage

from xgx.agents.composite import CompositeAgent
from xgx.agents.frontier import FrontierExplorer, WeightedFrontierExplorer, frontier_expert
from xgx.envs.objectnav.dataset import SPLIT_SEEDS
from xgx.envs.objectnav.house import House, generate_house
from xgx.exploit.handover import HandoverPreset
from xgx.exploit.local_map import CellGrid
from xgx.task.pose import episode_to_world
from xgx.task.spec import CATEGORIES

RoomSource = Literal["oracle", "seen"]
PRIOR_HOUSES = 100
"""train houses the prior counts (the train split's default houses, seeds 0..99)"""


@dataclass(frozen=True)
class RoomPrior:
    """`by_kind[kind][c]`: P(category c in a room of that kind); `marginal[c]`: over all rooms."""

    by_kind: dict[str, np.ndarray]
    marginal: np.ndarray
    rooms: int


def count_prior(houses: list[House]) -> RoomPrior:
    """`RoomPrior` from the rooms of `houses`: per kind, the fraction of its rooms holding at
    least one object of each category."""
    n_kind: dict[str, int] = {}
    has: dict[str, np.ndarray] = {}
    for house in houses:
        for room in house.rooms:
            n_kind[room.kind] = n_kind.get(room.kind, 0) + 1
            row = has.setdefault(room.kind, np.zeros(len(CATEGORIES)))
            held = {o.category_id for o in house.objects if o.room == room.index}
            row[[c for c in held if c >= 0]] += 1
    total = sum(n_kind.values())
    by_kind = {kind: has[kind] / n for kind, n in n_kind.items()}
    marginal = sum(has.values(), np.zeros(len(CATEGORIES))) / max(total, 1)
    return RoomPrior(by_kind, marginal, total)


@lru_cache(maxsize=1)
def room_prior_table(houses: int = PRIOR_HOUSES) -> RoomPrior:
    """The prior over the first `houses` train houses (about 1 s to generate them)."""
    first = SPLIT_SEEDS["train"]
    return count_prior([generate_house(first + k) for k in range(houses)])


def room_of_cells(grid: CellGrid, house: House, start: tuple[float, float, float]) -> np.ndarray:
    """(n, n) int: the index of the room whose rectangle holds each cell's centre (episode
    frame of the episode that started at world pose `start`), -1 outside every room."""
    idx = np.arange(grid.n)
    world = episode_to_world(start, grid.cell_center(*np.meshgrid(idx, idx, indexing="ij")))
    out = np.full((grid.n, grid.n), -1, np.int32)
    for room in house.rooms:
        r = room.rect
        inside = (world[..., 0] >= r.x0) & (world[..., 0] < r.x1)
        inside &= (world[..., 1] >= r.y0) & (world[..., 1] < r.y1)
        out[inside] = room.index
    return out


@dataclass
class RoomPriorConfig:
    rooms: RoomSource = "oracle"
    weight_m: float = 6.0
    """metres of path a frontier in a room without the goal's category costs extra (chosen on
    100 val episodes among 4, 6 and 15 m, which score within 0.003 SPL of each other)"""
    seen_m2: float = 2.0
    """`rooms="seen"`: free floor of a room in the map before its kind counts as known"""


class RoomPriorExplorer(WeightedFrontierExplorer):
    """A frontier explorer choosing its frontier by a room prior; see the module docstring."""

    def __init__(self, env: Any, base: FrontierExplorer, cfg: RoomPriorConfig) -> None:
        super().__init__(base, cfg.weight_m)
        self.env = env
        self.prior_cfg = cfg
        self._rooms: np.ndarray | None = None
        self._room_weight = np.zeros(0)

    def reset(self) -> None:
        super().reset()
        self._rooms = None

    def _episode_rooms(self) -> np.ndarray:
        env = getattr(self.env, "unwrapped", self.env)
        start = env.start_pose
        rooms = room_of_cells(self.map, env.scene.house, (start.x_m, start.y_m, start.yaw_rad))
        prior = room_prior_table()
        c = CATEGORIES.index(env.episode.object_category)
        kinds = [room.kind for room in env.scene.house.rooms]
        # the last entry serves index -1 (outside every room): the marginal
        self._room_weight = np.array([prior.by_kind[k][c] for k in kinds] + [prior.marginal[c]])
        self._marginal = float(prior.marginal[c])
        return rooms

    def cell_weights(self) -> np.ndarray:
        """(n, n) the prior weight of each map cell under the configured room source."""
        if self._rooms is None:
            self._rooms = self._episode_rooms()
        weight = self._room_weight[self._rooms]
        if self.prior_cfg.rooms == "seen":
            n_rooms = len(self._room_weight) - 1
            free = ndimage.sum(self.free, self._rooms, index=np.arange(n_rooms))
            known = np.append(
                np.asarray(free) * self.cfg.cell_m**2 >= self.prior_cfg.seen_m2, False
            )
            weight = np.where(known[self._rooms], weight, self._marginal)
        return weight

    def frontier_weights(self, frontier: np.ndarray) -> np.ndarray:
        return self.cell_weights()


def frontier_room_prior(
    env: Any,
    rooms: RoomSource = "oracle",
    weight_m: float = 6.0,
    seen_m2: float = 2.0,
    delta_m: float | None = None,
    handover: HandoverPreset = "frontier",
) -> CompositeAgent:
    """`--agent frontier_room_prior`: `--agent frontier` (its hand-over and exploit module) with
    the room-prior explorer; privileged (reads the house). See the module docstring."""
    agent = frontier_expert(env, delta_m=delta_m, handover=handover)
    base = agent.explorer
    assert isinstance(base, FrontierExplorer)
    agent.explorer = RoomPriorExplorer(env, base, RoomPriorConfig(rooms, weight_m, seen_m2))
    return agent
