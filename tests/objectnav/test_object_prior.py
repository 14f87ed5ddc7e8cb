"""The object-prior frontier explorer (`xgx.agents.object_prior`): the co-occurrence table
counted from rooms, seen objects mapped to the cells under their pixels, frontier weights from
the objects near each cluster, and the agent on a real episode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from xgx.agents.frontier import FrontierExplorer
from xgx.agents.object_prior import (
    ObjectPriorExplorer,
    cooccurrence_table,
    count_cooccurrence,
)
from xgx.envs.objectnav.house import House, HouseObject, Rect, Room
from xgx.exploit.camera import PinholeCamera
from xgx.task.spec import CATEGORY_ID as C


def house_of(kinds: list[str], objects: list[tuple[str | None, int]]) -> House:
    grey = (0.5, 0.5, 0.5, 1.0)
    rooms = [
        Room(i, k, Rect(2 * i, 0, 2 * i + 2, 2), grey, grey, "wood") for i, k in enumerate(kinds)
    ]
    box = Rect(0.0, 0.0, 0.1, 0.1)
    objs = [HouseObject(i, "x", c, room, box, 0.5, []) for i, (c, room) in enumerate(objects)]
    return House(0, 10.0, 2.0, rooms, [], [], objs)


def test_cooccurrence_counts_rooms() -> None:
    house = house_of(
        ["bedroom", "bedroom", "living_room", "bathroom"],
        [("bed", 0), ("chair", 0), ("chair", 0), ("bed", 1), ("sofa", 2), ("chair", 2)]
        + [("tv_monitor", 2), ("toilet", 3), (None, 3)],
    )
    table = count_cooccurrence([house])
    assert table.rooms == 4
    assert table.given[C["bed"], C["chair"]] == 0.5  # one of the two rooms with a bed
    assert table.given[C["chair"], C["bed"]] == 0.5  # chairs in a bedroom and the living room
    assert table.given[C["sofa"], C["tv_monitor"]] == 1.0
    assert table.given[C["toilet"], C["toilet"]] == 1.0
    assert table.given[C["toilet"], C["bed"]] == 0.0
    assert table.given[C["plant"]].sum() == 0.0  # never seen: a row of 0
    assert table.marginal[C["chair"]] == 0.5 and table.marginal[C["toilet"]] == 0.25


def test_train_table_follows_the_generator() -> None:
    table = cooccurrence_table()
    for other in ("bed", "sofa", "tv_monitor", "chair"):
        assert table.given[C[other], C["toilet"]] == 0.0, other  # toilets share no room
    assert table.given[C["bed"], C["sofa"]] == 0.0
    assert table.given[C["sofa"], C["tv_monitor"]] >= 0.9  # living rooms: sofa and tv
    assert np.allclose(np.diag(table.given), 1.0)
    assert table.rooms > 300


def explorer() -> ObjectPriorExplorer:
    cam = PinholeCamera(64, 64, math.radians(79.0), 0.88)
    return ObjectPriorExplorer(FrontierExplorer(cam))


def test_seen_objects_land_under_their_pixels() -> None:
    """A wall 2 m ahead with a bed's pixels in the left quarter of the image: the bed's cells
    are 2 m ahead and left of the axis; a sofa 7 m ahead (beyond 6 m) is not mapped."""
    ex = explorer()
    cam = ex.camera
    depth = np.full((cam.height, cam.width, 1), 2.0, np.float32)
    semantic = np.full((cam.height, cam.width), -1, np.int32)
    semantic[20:40, :16] = C["bed"]
    obs = {
        "depth": depth,
        "semantic": semantic,
        "gps": np.zeros(2),
        "compass": np.zeros(1),
        "objectgoal": np.array([C["toilet"]]),
    }
    ex.update_map(obs)
    assert ex.goal == C["toilet"]
    bx, by = np.nonzero(ex.seen[C["bed"]])
    xy = ex.map.cell_center(bx, by)
    assert np.allclose(xy[:, 0], 2.0, atol=0.1)
    assert (xy[:, 1] > 0.5).all()  # left of the optical axis: +Y
    assert ex.seen.sum() == ex.seen[C["bed"]].sum()
    far = dict(obs, depth=np.full_like(depth, 7.0), semantic=np.where(semantic >= 0, C["sofa"], -1))
    ex.map_objects(far, (0.0, 0.0, 0.0))
    assert not ex.seen[C["sofa"]].any()


def test_frontier_weights_from_nearby_objects() -> None:
    """Seeking a toilet: a frontier cluster 1 m from a seen bed weighs 0 (no bedroom has a
    toilet), one 5 m from it the toilet's marginal; seeking a tv, the cluster by a seen sofa
    weighs P(tv | sofa)."""
    ex = explorer()
    table = cooccurrence_table()
    m = ex.map
    frontier = np.zeros(m.obstacles.shape, bool)
    near = m.to_cells(np.array([[3.0, 1.0], [3.0, 1.1]]))
    far = m.to_cells(np.array([[3.0, -5.0], [3.0, -5.1]]))
    frontier[near] = True
    frontier[far] = True
    ex.seen[C["bed"]][m.to_cells(np.array([[3.0, 2.0]]))] = True
    ex.goal = C["toilet"]
    w = ex.frontier_weights(frontier)
    assert (w[near] == 0.0).all()
    assert w[far] == pytest.approx(table.marginal[C["toilet"]])
    assert (w[~frontier] == 0.0).all()
    ex.seen[:] = False
    ex.seen[C["sofa"]][m.to_cells(np.array([[3.0, 2.0]]))] = True
    ex.goal = C["tv_monitor"]
    w = ex.frontier_weights(frontier)
    assert w[near] == pytest.approx(table.given[C["sofa"], C["tv_monitor"]])
    assert w[far] == pytest.approx(table.marginal[C["tv_monitor"]])


def test_agent_runs_an_episode(small_dataset: str) -> None:
    """`--agent frontier_object_prior` through the registry: it moves, maps the goal
    categories it sees, and reset clears them."""
    from xgx.agents.registry import make_agent
    from xgx.envs.objectnav.env import ObjectNavEnv
    from xgx.eval.objectnav import run_episode

    env = ObjectNavEnv(dataset_path=small_dataset, camera="32x32", max_steps=60)
    env.reset(seed=0)
    agent = make_agent("frontier_object_prior", env, radius_m="2.0", stale_steps="20")
    assert agent.explorer.prior_cfg.radius_m == 2.0
    assert agent.explorer.cfg.stale_steps == 20  # the frontier explorer's, passed on
    record = run_episode(env, agent, 0)
    assert record["num_steps"] > 0 and record["path_length"] > 0.5
    assert agent.explorer.goal == C[record["object_category"]]
    agent.reset()
    assert not agent.explorer.seen.any() and agent.explorer.goal is None
    env.close()
