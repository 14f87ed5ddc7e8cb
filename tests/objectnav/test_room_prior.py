"""The room-prior frontier explorer (`xgx.agents.room_prior`): the prior counted from rooms, the
room of each map cell through the episode frame, the frontier choice against hand-computed
costs, and the agent on a real episode (where `seen` knows only the rooms it has looked into)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from xgx.agents.frontier import choose_frontier
from xgx.agents.room_prior import count_prior, room_of_cells, room_prior_table
from xgx.envs.objectnav.house import House, HouseObject, Rect, Room
from xgx.exploit.local_map import CellGrid
from xgx.task.spec import CATEGORIES


def house_of(rooms: list[tuple[str, Rect]], objects: list[tuple[str | None, int]]) -> House:
    grey = (0.5, 0.5, 0.5, 1.0)
    rs = [Room(i, kind, rect, grey, grey, "wood") for i, (kind, rect) in enumerate(rooms)]
    box = Rect(0.0, 0.0, 0.1, 0.1)
    objs = [HouseObject(i, "x", c, room, box, 0.5, []) for i, (c, room) in enumerate(objects)]
    return House(0, 10.0, 10.0, rs, [], [], objs)


def test_prior_counts_rooms_that_hold_a_category() -> None:
    a = house_of(
        [("bathroom", Rect(0, 0, 2, 2)), ("bedroom", Rect(2, 0, 6, 4))],
        [("toilet", 0), ("bed", 1), ("chair", 1), ("chair", 1), (None, 0)],
    )
    b = house_of([("bathroom", Rect(0, 0, 2, 2))], [("plant", 0)])
    prior = count_prior([a, b])
    c = {name: i for i, name in enumerate(CATEGORIES)}
    assert prior.rooms == 3
    assert prior.by_kind["bathroom"][c["toilet"]] == 0.5  # one of two bathrooms
    assert prior.by_kind["bathroom"][c["plant"]] == 0.5
    assert prior.by_kind["bedroom"][c["chair"]] == 1.0  # two chairs, one room
    assert prior.by_kind["bedroom"][c["bed"]] == 1.0
    assert prior.marginal[c["chair"]] == pytest.approx(1 / 3)
    assert prior.marginal[c["sofa"]] == 0.0


def test_train_houses_prior_follows_the_generator() -> None:
    """The generator's room priors (xgx.envs.objectnav.house.layout): toilets only in
    bathrooms, beds in bedrooms, sofas in living rooms; plants anywhere."""
    prior = room_prior_table()
    c = {name: i for i, name in enumerate(CATEGORIES)}
    assert prior.by_kind["bathroom"][c["toilet"]] >= 0.95
    assert prior.by_kind["bedroom"][c["bed"]] >= 0.9
    assert prior.by_kind["living_room"][c["sofa"]] >= 0.9
    for kind, row in prior.by_kind.items():
        if kind != "bathroom":
            assert row[c["toilet"]] == 0.0, kind
        if kind != "living_room":
            assert row[c["sofa"]] == 0.0, kind
        assert row[c["plant"]] > 0.3, kind
    assert prior.rooms > 300


def test_room_of_cells_in_the_episode_frame() -> None:
    """Start at world (3, 1) facing north: episode +X (forward) is world +y, episode +Y (left)
    is world -x."""
    house = house_of([("bathroom", Rect(0, 0, 4, 2)), ("bedroom", Rect(0, 2, 4, 6))], [])
    grid = CellGrid((0.0, 0.0), 20.0, 0.1)
    rooms = room_of_cells(grid, house, (3.0, 1.0, math.pi / 2))

    def at(x: float, y: float) -> int:
        ix, iy = grid.to_cells(np.array([[x, y]]))
        return int(rooms[ix[0], iy[0]])

    assert at(0.05, 0.05) == 0  # the start, in the bathroom
    assert at(2.0, 0.0) == 1  # 2 m ahead: world (3, 3)
    assert at(0.0, 2.0) == 0  # 2 m left: world (1, 1)
    assert at(0.0, -2.0) == -1  # 2 m right: world (5, 1), outside the house
    assert at(-2.0, 0.0) == -1  # 2 m behind: world (3, -1)


def clusters() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two frontier clusters on a 20x20 map: A (cells x=2, y=2..4) 2 m away in a room without
    the goal's category, B (x=15, y=10..12) 5 m away in a room with it."""
    frontier = np.zeros((20, 20), bool)
    frontier[2, 2:5] = True
    frontier[15, 10:13] = True
    distance = np.full((20, 20), np.inf)
    distance[2, 2:5] = [2.0, 2.1, 2.2]
    distance[15, 10:13] = [5.0, 5.1, 5.2]
    weight = np.zeros((20, 20))
    weight[10:, :] = 1.0
    return frontier, distance, weight


def test_choose_frontier_costs() -> None:
    frontier, distance, weight = clusters()
    a, b = np.zeros_like(frontier), np.zeros_like(frontier)
    a[2, 2:5] = True
    b[15, 10:13] = True
    # nearest without a prior; A costs 2 + 6 = 8 against B's 5 at weight 6 m; 2 + 2 = 4 < 5
    assert (choose_frontier(frontier, distance, weight, 0.0) == a).all()
    assert (choose_frontier(frontier, distance, weight, 6.0) == b).all()
    assert (choose_frontier(frontier, distance, weight, 2.0) == a).all()
    # an unreachable cluster is never chosen over a reachable one
    far = distance.copy()
    far[15, 10:13] = np.inf
    assert (choose_frontier(frontier, far, weight, 100.0) == a).all()
    # none reachable: the prior alone decides
    none = np.full_like(distance, np.inf)
    assert (choose_frontier(frontier, none, weight, 6.0) == b).all()
    assert not choose_frontier(np.zeros_like(frontier), distance, weight, 6.0).any()


def test_agent_runs_an_episode_and_seen_knows_only_seen_rooms(small_dataset: str) -> None:
    """`--agent frontier_room_prior` through the registry on a real episode: it moves, and the
    agent's `seen` weights equal the oracle's in the rooms with >= 2 m^2 of free floor in its
    map (0.1 m cells) and the marginal elsewhere; `oracle` gives every cell its room's prior."""
    from xgx.agents.registry import make_agent
    from xgx.envs.objectnav.env import ObjectNavEnv
    from xgx.eval.objectnav import run_episode

    env = ObjectNavEnv(dataset_path=small_dataset, camera="32x32", max_steps=40)
    env.reset(seed=0)
    seen = make_agent("frontier_room_prior", env, rooms="seen")
    record = run_episode(env, seen, 0)
    assert record["num_steps"] > 0 and record["path_length"] > 0.5
    explorer = seen.explorer
    weight = explorer.cell_weights()
    rooms, oracle = explorer._rooms, explorer._room_weight[explorer._rooms]
    seen_m2 = [explorer.free[rooms == i].sum() * 0.01 for i in range(len(env.scene.house.rooms))]
    assert max(seen_m2) >= 2.0  # it has seen at least one room
    for i, m2 in enumerate(seen_m2):
        expected = oracle[rooms == i] if m2 >= 2.0 else explorer._marginal
        assert (weight[rooms == i] == expected).all(), (i, m2)
    assert (weight[rooms == -1] == explorer._marginal).all()
    explorer.prior_cfg.rooms = "oracle"
    assert (explorer.cell_weights() == oracle).all()
    env.close()
