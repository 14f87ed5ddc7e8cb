"""What the explorer learned (issue 21 item 4): the trace facts on hand-made trajectories (first
seen, goal rooms, P(STOP)), the eval record carrying them beside unchanged older facts, and
benchmarks/explorer_analysis.py on hand-made episode files, old ones included."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from benchmark_scripts import load
from conftest import box_object, hand_made_house
from xgx.envs.objectnav.house import Door, Rect
from xgx.envs.objectnav.navigation import NavGrid
from xgx.eval import failures
from xgx.eval.trace import (
    EpisodeTrace,
    GoalRooms,
    Tracer,
    episode_facts,
    explore_stop_prob_mean,
    first_seen_step,
    goal_rooms,
    room_prior_facts,
)
from xgx.task import metrics
from xgx.task.spec import CATEGORY_ID

ROOT = Path(__file__).resolve().parents[2]
NEW_FACTS = (
    "gt_goal_first_seen_step",
    "goal_room_first_entered_step",
    "goal_room_step_fraction_before_seen",
    "goal_room_area_fraction",
    "explore_stop_prob_mean",
)
LEFT, RIGHT = Rect(0.0, 0.0, 4.0, 3.0), Rect(4.0, 0.0, 7.0, 3.0)


def two_room_house() -> Any:
    """Rooms [0, 4] x [0, 3] (a chair) and [4, 7] x [0, 3] (a toilet), one doorway."""
    toilet = box_object("toilet", Rect(5.5, 1.0, 6.0, 1.5), 0.4, object_id=0)
    chair = box_object("chair", Rect(1.0, 1.0, 1.5, 1.5), 0.9, object_id=1)
    return hand_made_house([LEFT, RIGHT], [Door("x", 4.0, 1.0, 2.0, (0, 1))], [toilet, chair])


def metre_grid() -> NavGrid:
    """1 m cells over the 7 x 3 m house, all navigable but two in the right room."""
    navigable = np.ones((3, 7), bool)
    navigable[1, 5] = navigable[2, 6] = False
    return NavGrid((0.0, 0.0), 1.0, 0.18, navigable)


def test_goal_rooms_and_their_share_of_the_navigable_area() -> None:
    house, grid = two_room_house(), metre_grid()
    toilet = goal_rooms(house, grid, "toilet")
    assert toilet.rects == (RIGHT,)
    assert toilet.area_fraction == pytest.approx(7 / 19)  # 9 cells, 2 blocked, of 19
    chair = goal_rooms(house, grid, "chair")
    assert chair.rects == (LEFT,) and chair.area_fraction == pytest.approx(12 / 19)
    assert goal_rooms(house, grid, "bed") == GoalRooms((), 0.0)  # no bed in the house
    # the dividing line x = 4 belongs to the room east of it (half-open rectangles)
    assert toilet.inside([(3.99, 1.5), (4.0, 1.5), (6.99, 2.9)]).tolist() == [False, True, True]


def walk(xs: list[float], seen_from: int | None) -> EpisodeTrace:
    """A trace along y = 1.5 through x = xs; the goal in view from observation `seen_from`
    (a sub-threshold sliver of goal just before it)."""
    fraction = [0.0] * len(xs)
    if seen_from is not None:
        fraction[seen_from:] = [0.02] * (len(xs) - seen_from)
        if seen_from > 0:
            fraction[seen_from - 1] = 0.0005  # below GT_SEEN_FRACTION: not in view
    return EpisodeTrace(
        pose=[(x, 1.5, 0.0, 0.0) for x in xs],
        gt_goal_fraction=fraction,
        gt_goal_distance_m=[2.0 if f else math.inf for f in fraction],
        action=[1] * (len(xs) - 1),
        phase=["explore"] * (len(xs) - 1),
    )


def test_room_prior_facts_by_hand() -> None:
    rooms = GoalRooms((RIGHT,), 0.4)
    xs = [1.0, 2.0, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5]  # in the goal room from observation 4
    t = walk(xs, seen_from=6)
    assert first_seen_step(t) == 6
    assert room_prior_facts(t, rooms) == {
        "goal_room_first_entered_step": 4,
        "goal_room_step_fraction_before_seen": pytest.approx(2 / 6),  # poses 0..5: 4 and 5
        "goal_room_area_fraction": 0.4,
    }
    # never seen: every action counts (poses 0..6; the last pose took none)
    never = room_prior_facts(walk(xs, None), rooms)
    assert first_seen_step(walk(xs, None)) is None
    assert never["goal_room_step_fraction_before_seen"] == pytest.approx(3 / 7)
    # in view from the start: no step before it
    assert room_prior_facts(walk(xs, 0), rooms)["goal_room_step_fraction_before_seen"] is None
    # starting in the goal room, and never entering one
    back = room_prior_facts(walk(xs[::-1], 3), rooms)
    assert back["goal_room_first_entered_step"] == 0
    assert back["goal_room_step_fraction_before_seen"] == pytest.approx(1.0)  # 5.5, 5.0, 4.5
    left = room_prior_facts(walk([1.0, 2.0, 3.0], None), rooms)
    assert left["goal_room_first_entered_step"] is None
    assert left["goal_room_step_fraction_before_seen"] == 0.0


def test_explore_stop_prob_mean_over_the_explorers_steps() -> None:
    t = walk([1.0, 1.25, 1.5, 1.75, 2.0], None)
    assert explore_stop_prob_mean(t) is None  # no probabilities: an agent without them
    t.phase = ["explore", "explore", "exploit", "fallback"]
    t.probs = [[p, 1 - p, 0, 0, 0, 0] for p in (0.1, 0.3, 0.9, 0.2)]
    assert explore_stop_prob_mean(t) == pytest.approx(0.2)  # the exploit step's 0.9 left out
    t.phase = ["exploit"] * 4
    assert explore_stop_prob_mean(t) is None


class FakeEnv:
    """What `Tracer.observe` reads of an env: pose, scene (house, grid), episode."""

    def __init__(self) -> None:
        self.scene = SimpleNamespace(house=two_room_house(), grid=metre_grid())
        self.episode = SimpleNamespace(object_category="toilet")
        self.pose = SimpleNamespace(x_m=1.0, y_m=1.5, yaw_rad=0.0, tilt_rad=0.0)


def obs_seeing(goal_pixels: int) -> dict[str, np.ndarray]:
    semantic = np.full((4, 4), -1, np.int32)
    semantic.flat[:goal_pixels] = CATEGORY_ID["toilet"]
    depth = np.full((4, 4, 1), 1.5, np.float32)
    return {"objectgoal": np.array([CATEGORY_ID["toilet"]]), "semantic": semantic, "depth": depth}


def test_tracer_takes_the_goal_rooms_and_the_explorers_probabilities() -> None:
    """A hand-driven episode through the tracer: east into the toilet's room, the toilet in
    view at observation 3, STOP; the new facts beside the older ones, which do not change."""
    env, tracer = FakeEnv(), Tracer()
    explorer = SimpleNamespace(last_probs=None)
    agent = SimpleNamespace(explorer=explorer, log=SimpleNamespace(phases=[]))
    tracer.observe(env, obs_seeing(0))
    steps = [(2.5, 0, 1, "explore", 0.1), (4.5, 0, 1, "explore", 0.3), (5.0, 4, 1, "exploit", 0.9)]
    steps += [(5.0, 8, 0, "exploit", 0.95)]
    for x, pixels, action, phase, p_stop in steps:
        explorer.last_probs = np.array([p_stop, 1 - p_stop, 0, 0, 0, 0])
        agent.log.phases.append(phase)
        tracer.acted(agent, action)
        env.pose = SimpleNamespace(x_m=x, y_m=1.5, yaw_rad=0.0, tilt_rad=0.0)
        tracer.observe(env, obs_seeing(pixels))
    trace = tracer.trace
    assert trace.goal_rooms == GoalRooms((RIGHT,), pytest.approx(7 / 19))
    facts = episode_facts(trace, env.scene.house, "toilet")
    assert facts["gt_goal_first_seen_step"] == 3
    assert facts["goal_room_first_entered_step"] == 2
    assert facts["goal_room_step_fraction_before_seen"] == pytest.approx(1 / 3)  # pose 2 of 0..2
    assert facts["goal_room_area_fraction"] == pytest.approx(7 / 19)
    assert facts["explore_stop_prob_mean"] == pytest.approx(0.2)
    # the older facts, as the code before these ones computes them (no rooms, no probabilities)
    older = episode_facts(
        dataclasses.replace(trace, goal_rooms=None, probs=[]), env.scene.house, "toilet"
    )
    assert older["explore_stop_prob_mean"] is None
    assert not set(older) & set(NEW_FACTS[1:4])
    assert {k: facts[k] for k in older if k not in NEW_FACTS} == {
        k: v for k, v in older.items() if k not in NEW_FACTS
    }
    assert facts["called_stop"] is True and facts["gt_goal_seen"] is True
    assert list(facts)[: len(older) - 2] == list(older)[: len(older) - 2]  # older keys first
    json.dumps(facts, allow_nan=False)
    assert "goal_rooms" not in trace.to_json()  # the kept trace's JSON is unchanged


def test_an_eval_record_carries_the_new_facts(
    small_dataset: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A rendered episode: the facts agree with the trace and the scene they came from, and the
    older facts are those of the same trace without goal rooms and probabilities."""
    from xgx.agents.registry import make_agent
    from xgx.envs.objectnav.env import ObjectNavEnv
    from xgx.eval import objectnav

    traces: list[EpisodeTrace] = []

    def keep(trace: EpisodeTrace, *args: Any) -> dict[str, Any]:
        traces.append(trace)
        return episode_facts(trace, *args)

    monkeypatch.setattr(objectnav, "episode_facts", keep)
    env = ObjectNavEnv(dataset_path=small_dataset, camera="32x32", max_steps=200)
    env.reset(seed=0)
    record = objectnav.run_episode(env, make_agent("shortest_path", env), 0)
    assert env.scene is not None and env.episode is not None
    scene, category = env.scene, env.episode.object_category
    env.close()
    (trace,) = traces
    assert record["gt_goal_first_seen_step"] == first_seen_step(trace) is not None
    assert record["gt_goal_seen"] is True
    assert 0 < record["goal_room_area_fraction"] <= 1
    rooms = goal_rooms(scene.house, scene.grid, category)
    assert trace.goal_rooms == rooms and rooms.rects
    assert {k: record[k] for k in NEW_FACTS[1:4]} == room_prior_facts(trace, rooms)
    assert record["explore_stop_prob_mean"] is None  # the oracle has no probabilities
    older = episode_facts(dataclasses.replace(trace, goal_rooms=None), scene.house, category)
    assert {k: record[k] for k in older} == older


# ------------------------------------------------------------------ the analysis script


def rec(i: int, category: str, success: bool, **kw: Any) -> dict[str, Any]:
    """A record with every field the analysis reads (a timeout failure unless told)."""
    r = {
        "episode_id": str(i),
        "episode_index": i,
        "object_category": category,
        "success": float(success),
        "spl": 0.5 if success else 0.0,
        "coverage": 0.4,
        "num_steps": 60 if success else 500,
        "called_stop": success,
        "stopped_by": "exploit" if success else None,
        "switched": success,
        "gt_goal_seen": success,
        "gt_goal_min_distance_m": 1.0 if success else None,
        "revisit_fraction": 0.1,
        "gt_goal_first_seen_step": 20 if success else None,
        "goal_room_first_entered_step": 10,
        "goal_room_step_fraction_before_seen": 0.5,
        "goal_room_area_fraction": 0.25,
        "explore_stop_prob_mean": None,
    }
    r.update(kw)
    return r


def write_eval(folder: Path, records: list[dict[str, Any]], sha: str = "abc") -> str:
    folder.mkdir(parents=True)
    (folder / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    (folder / "summary.json").write_text(json.dumps({"dataset_sha256": sha, "dataset": "d"}))
    return str(folder)


def frontier_and_xgx() -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """6 paired episodes, 3 bed and 3 toilet. The reference wins episodes 1 (bed: xgx stops by
    a chair) and 4 (toilet: xgx runs out of steps, goal never seen); xgx wins episode 2."""
    frontier = [
        rec(0, "bed", True, spl=0.6, gt_goal_first_seen_step=30),
        rec(1, "bed", True, spl=0.4, gt_goal_first_seen_step=10),
        rec(2, "bed", False, goal_room_step_fraction_before_seen=None),
        rec(3, "toilet", True, spl=0.9, goal_room_step_fraction_before_seen=0.1),
        rec(4, "toilet", True, spl=0.3, goal_room_area_fraction=0.1),
        rec(5, "toilet", True, spl=0.3, gt_goal_first_seen_step=50),
    ]
    xgx = [
        rec(0, "bed", True, spl=0.8, explore_stop_prob_mean=0.02, gt_goal_first_seen_step=8),
        rec(1, "bed", False, **WRONG_OBJECT, explore_stop_prob_mean=0.04),
        rec(2, "bed", True, spl=0.5, explore_stop_prob_mean=0.06),
        rec(3, "toilet", True, spl=0.7, explore_stop_prob_mean=0.0),
        rec(4, "toilet", False, explore_stop_prob_mean=0.01, goal_room_first_entered_step=None),
        rec(5, "toilet", True, spl=0.2, explore_stop_prob_mean=0.01),
    ]
    return frontier, xgx


WRONG_OBJECT = {
    "num_steps": 80,
    "called_stop": True,
    "stopped_by": "explore",
    "stop_other_distance_m": 0.5,
    "stop_goal_distance_m": 3.0,
    "gt_goal_first_seen_step": 40,
    "gt_goal_seen": True,
}


def test_per_category_numbers_by_hand(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    ea = load("explorer_analysis")
    frontier, xgx = frontier_and_xgx()
    dirs = [write_eval(tmp_path / "f", frontier), write_eval(tmp_path / "x", xgx)]
    out = tmp_path / "out"
    assert ea.main([*dirs, "--names", "frontier", "xgx", "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result == json.loads((out / "analysis.json").read_text())
    assert (out / "analysis.png").stat().st_size > 10_000
    assert result["categories"] == ["bed", "toilet"] and result["episodes"] == 6

    f, x = result["agents"]["frontier"], result["agents"]["xgx"]
    bed, toilet = f["by_category"]["bed"], f["by_category"]["toilet"]
    assert bed["success"]["mean"] == pytest.approx(2 / 3)
    assert bed["success"]["ci95"] == pytest.approx(list(metrics.wilson_ci95(2, 3)[1:]))
    assert bed["spl"]["mean"] == pytest.approx((0.6 + 0.4) / 3)
    assert bed["goal_seen"]["mean"] == pytest.approx(2 / 3)
    assert bed["first_seen_step_median"] == 20 and bed["first_seen_episodes"] == 2  # 30, 10
    assert toilet["first_seen_step_median"] == 20  # 20, 20, 50
    assert f["overall"]["first_seen_step_median"] == 20  # 10 20 20 30 50
    assert f["overall"]["explore_stop_prob"] is None  # no probabilities: n/a
    # room prior: 0.5 / 0.25 = 2 twice (episode 2 has no share) on beds; toilets 0.4, 5, 2
    assert bed["room_prior_ratio"]["mean"] == pytest.approx(2.0)
    assert bed["goal_room_area_share"]["mean"] == pytest.approx(0.25)
    assert toilet["room_prior_ratio"]["mean"] == pytest.approx((0.4 + 5 + 2) / 3)
    assert toilet["room_prior_ratio"]["ci95"][0] == pytest.approx(
        max(0.0, metrics.mean_ci95([0.4, 5.0, 2.0])[1])
    )
    assert toilet["goal_room_share_before_seen"]["mean"] == pytest.approx((0.1 + 0.5 + 0.5) / 3)
    # entered (step 10) before first seen (step 20, or never): all but bed episode 1 (10 = 10)
    assert bed["goal_room_entered_before_seen"]["mean"] == pytest.approx(2 / 3)
    assert x["by_category"]["bed"]["explore_stop_prob"]["mean"] == pytest.approx(0.04)
    assert x["overall"]["explore_stop_prob"]["mean"] == pytest.approx(0.14 / 6)
    assert x["by_category"]["toilet"]["success"]["mean"] == pytest.approx(2 / 3)

    wins = result["reference_wins"]["xgx"]
    assert wins["reference_wins"] == 2 and wins["other_wins"] == 1
    assert wins["episodes"] == ["1", "4"]
    assert failures.classify(xgx[1]) == "stopped_at_wrong_object"
    assert wins["by_failure_class"] == {"stopped_at_wrong_object": 1, "timeout": 1}
    assert wins["by_category"] == {
        "bed": {"reference_wins": 1, "other_wins": 1},
        "toilet": {"reference_wins": 1, "other_wins": 0},
    }
    there = wins["there"]
    assert there["other_goal_seen"]["mean"] == 0.5 and there["other_first_seen_step_median"] == 40
    assert there["reference_first_seen_step_median"] == 15  # 10 and 20
    assert there["other_goal_room_entered"]["mean"] == 0.5

    md = (out / "analysis.md").read_text()
    assert "| frontier | 6 | 0.833 [" in md and "| bed: xgx | 3 | 0.667 [" in md
    assert "| stopped_at_wrong_object | 1 |" in md and "| toilet | 1 | 0 |" in md


def test_where_the_spl_goes_on_the_episodes_both_succeed_in() -> None:
    """Episodes 0, 3 and 5 are the ones both agents succeed in (see `frontier_and_xgx`)."""
    ea = load("explorer_analysis")
    frontier, xgx = frontier_and_xgx()
    xgx[0].update(path_length=6.0, geodesic_distance=3.0, collisions=2)
    c = ea.common_successes({"frontier": frontier, "xgx": xgx})
    assert c["episodes"] == 3
    f, x = c["agents"]["frontier"], c["agents"]["xgx"]
    assert f["spl"]["mean"] == pytest.approx((0.6 + 0.9 + 0.3) / 3)
    assert f["steps_before_seen"]["mean"] == pytest.approx((30 + 20 + 50) / 3)
    assert f["steps_after_seen"]["mean"] == pytest.approx((30 + 40 + 10) / 3)  # 60 steps each
    assert x["steps_before_seen"]["mean"] == pytest.approx((8 + 20 + 20) / 3)
    assert x["path_over_geodesic"]["mean"] == 2.0 and x["collisions"]["n"] == 1
    assert f["path_over_geodesic"] is None and f["collisions"] is None  # fields absent: n/a
    lines = ea.common_lines(c)
    assert lines[0] == "## Where the SPL goes: the 3 episodes every agent succeeds in"
    assert lines[-2].startswith("| frontier | 0.600 [") and lines[-2].endswith("| n/a | n/a |")


def test_older_evaluations_say_n_a(tmp_path: Path) -> None:
    """Records from before the facts existed: no crash; the columns they lack are n/a, and a
    kept trace gives the first-seen step and P(STOP) back. Episodes are matched by id."""
    ea = load("explorer_analysis")
    frontier, _ = frontier_and_xgx()
    old = [{k: v for k, v in r.items() if k not in NEW_FACTS} for r in frontier]
    traced = walk([1.0, 2.0, 3.0, 4.0], seen_from=2)
    traced.probs = [[0.1, 0.9, 0, 0, 0, 0], [0.3, 0.7, 0, 0, 0, 0], [0.2, 0.8, 0, 0, 0, 0]]
    old[0]["trace"] = traced.to_json()
    records, sources = ea.load_folders(
        [write_eval(tmp_path / "f", frontier), write_eval(tmp_path / "o", old[4::-1])],
        ["frontier", "old"],
    )
    assert [r["episode_id"] for r in records["old"]] == ["0", "1", "2", "3", "4"]  # 5 dropped
    assert sources["old"]["episodes_read"] == sources["old"]["episodes_used"] == 5
    result = ea.analyse(records)
    o = result["agents"]["old"]["overall"]
    assert o["success"]["mean"] == pytest.approx(4 / 5)
    assert o["first_seen_step_median"] == 2 and o["first_seen_episodes"] == 1  # the trace's
    assert o["explore_stop_prob"]["mean"] == pytest.approx(0.2)
    assert o["room_prior_ratio"] is None and o["goal_room_entered_before_seen"] is None
    assert result["reference_wins"]["old"]["reference_wins"] == 0
    md = ea.markdown(result, sources)
    assert "| old | 5 | 0.800 [" in md
    assert md.split("| old | 5 |")[1].splitlines()[0].count("n/a") == 4
    ea.plot(result, tmp_path / "a.png")


def test_the_inputs_are_checked(tmp_path: Path) -> None:
    ea = load("explorer_analysis")
    frontier, xgx = frontier_and_xgx()
    a = write_eval(tmp_path / "a", frontier, sha="one")
    b = write_eval(tmp_path / "b", xgx, sha="two")
    with pytest.raises(SystemExit, match="different episode files"):
        ea.load_folders([a, b], ["a", "b"])
    with pytest.raises(SystemExit, match="2 folders but 1 names"):
        ea.load_folders([a, b], ["a"])
    swapped = [dict(r, object_category="chair") for r in xgx]
    c = write_eval(tmp_path / "c", swapped, sha="one")
    with pytest.raises(SystemExit, match="episode 0 has goals"):
        ea.load_folders([a, c], ["a", "c"])


def test_the_output_paths_are_spelled_out_for_the_provenance_check() -> None:
    ea = load("explorer_analysis")
    assert ea.OUT == "results/objectnav/explorer_analysis"
    for name in ("analysis.json", "analysis.md", "analysis.png"):
        assert f"{ea.OUT}/{name}" in (ROOT / "benchmarks/explorer_analysis.py").read_text()
