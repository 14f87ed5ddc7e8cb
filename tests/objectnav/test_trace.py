"""Trace facts (xgx.eval.trace): revisits, nearest objects, and a traced episode end to end."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from xgx.envs.objectnav import dataset as ds
from xgx.eval.trace import STOP_NEAR_M, EpisodeTrace, revisit_fraction


def test_revisit_fraction_by_hand() -> None:
    straight = [(0.25 + 0.5 * i, 0.25, 0.0) for i in range(5)]
    assert revisit_fraction(straight) == 0.0
    # turning in place (same cell) is not a move
    assert revisit_fraction([(0.1, 0.1, 0.0), (0.1, 0.1, 1.0), (0.2, 0.2, 2.0)]) == 0.0
    # out and back: cells a b c b a -> 2 of 4 moves return
    back = [(0.25, 0.25, 0), (0.75, 0.25, 0), (1.25, 0.25, 0), (0.75, 0.25, 0), (0.25, 0.25, 0)]
    assert revisit_fraction(back) == pytest.approx(0.5)
    loop = [(0.25, 0.25, 0), (0.75, 0.25, 0)] * 10
    assert revisit_fraction(loop) == pytest.approx(18 / 19)


def test_trace_json_round_trip_keeps_inf() -> None:
    t = EpisodeTrace(
        pose=[(1.0, 2.0, 0.5, 0.0), (1.25, 2.0, 0.5, 0.0)],
        gt_goal_fraction=[0.0, 0.01],
        gt_goal_distance_m=[math.inf, 2.0],
        action=[1],
        phase=["explore"],
        perceived_goal_distance_m=[math.inf],
        probs=[[0.1, 0.5, 0.2, 0.2, 0.0, 0.0]],
    )
    d = json.loads(json.dumps(t.to_json(), allow_nan=False))
    back = EpisodeTrace.from_json(d)
    assert back.gt_goal_distance_m == [math.inf, 2.0]
    assert back.perceived_goal_distance_m == [math.inf]
    assert back.pose[1] == (1.25, 2.0, 0.5, 0.0)


def test_traced_episode_facts(small_dataset: str) -> None:
    """The oracle reaches the goal: the goal was in view by ground truth, near, and the trace
    replays the episode's poses one per observation."""
    from xgx.agents.registry import make_agent
    from xgx.envs.objectnav.env import ObjectNavEnv
    from xgx.eval.objectnav import run_episode

    env = ObjectNavEnv(dataset_path=small_dataset, camera="32x32", max_steps=200)
    env.reset(seed=0)
    agent = make_agent("shortest_path", env)
    record = run_episode(env, agent, 0, keep_trace=True)
    trace = record["trace"]
    assert record["success"] == 1.0
    assert len(trace["pose"]) == len(trace["action"]) + 1 == record["num_steps"] + 1
    assert record["gt_goal_seen"] is True
    assert record["gt_goal_min_distance_m"] < 1.5
    assert record["called_stop"] is True and trace["action"][-1] == 0
    assert record["stop_goal_distance_m"] <= STOP_NEAR_M
    assert set(trace["phase"]) == {"explore"}
    assert np.isclose(trace["pose"][0][0], env.start_pose.x_m, atol=1e-3)
    json.dumps(record, allow_nan=False)
    env.close()


def test_replay_re_renders_what_the_agent_saw(small_dataset: str, tmp_path: Path) -> None:
    """`xgx eval --trace` then `xgx objectnav replay`: the replayed frames are the observations
    of the evaluated episode, bit for bit, and the PNG and MP4 are written."""
    from xgx.envs.objectnav.env import ObjectNavEnv
    from xgx.eval import objectnav
    from xgx.eval.trace import EpisodeTrace
    from xgx.eval.viewer import replay as viewer

    out = tmp_path / "eval"
    args = ["--agent", "shortest_path", "--dataset", small_dataset, "--episodes", "1"]
    args += ["--camera", "32x32", "--no-progress", "--trace", "--out-dir", str(out)]
    assert objectnav.main(args) == 0
    record = json.loads((out / "episodes.jsonl").read_text().splitlines()[0])
    trace = EpisodeTrace.from_json(record["trace"])

    env = ObjectNavEnv(dataset_path=small_dataset, camera="32x32")
    obs, _ = env.reset(seed=0, options={"episode_index": 0})
    observed = [obs["rgb"]]
    for a in trace.action:
        obs, *_ = env.step(a)
        observed.append(obs["rgb"])
    assert env.scene is not None
    frames = viewer.video_frames(env.scene, env.renderer, record, trace, scale=1)
    assert len(frames) == len(observed) == record["num_steps"] + 1
    for frame, rgb in zip(frames, observed, strict=True):
        assert np.array_equal(frame[3:29, 3:29], rgb[3:29, 3:29])  # inside the phase border
    env.close()

    assert viewer.main(["--records", str(out / "episodes.jsonl"), "--video"]) == 0
    written = sorted(p.name for p in out.glob("replay_0_*"))
    assert written == ["replay_0_success.mp4", "replay_0_success.png"]


def test_replay_draws_the_evaluations_switch_distance() -> None:
    """The goal-distance plot's line is the evaluation's switch, not always the paper's 2.5 m."""
    from xgx.eval.viewer.replay import switch_distance

    policy = {"agent_options": {"checkpoint": "c.pt", "exploit": True}, "handover": "frontier"}
    assert switch_distance(policy) == (5.0, "range")
    assert switch_distance({**policy, "handover": "xgx"}) == (2.5, "z-depth")
    assert switch_distance({"agent_options": {"handover": "xgx", "delta_m": "2.0"}}) == (
        2.0,
        "z-depth",
    )
    assert switch_distance({}) == (2.5, "z-depth")  # a summary from before the presets
    assert switch_distance(policy, delta_m=4.0) == (4.0, "range")  # --delta-m wins


def test_summary_intervals_stay_inside_the_metric_range() -> None:
    from xgx.eval.objectnav import summarize

    records = [
        {"success": 1.0, "spl": 0.95, "coverage": 0.99, "num_steps": 10},
        {"success": 0.0, "spl": 0.0, "coverage": 0.5, "num_steps": 500},
    ]
    s = summarize(records)
    assert s["spl_ci95"][0] == 0.0 and s["coverage_ci95"][1] == 1.0
    assert s["num_steps_ci95"][0] == 0.0 and s["num_steps_ci95"][1] > 500


def test_trace_keeps_the_exploit_planners_goal_distance(tmp_path: Path) -> None:
    """On a last-mile start the exploit module acts: its goal distance is traced on exploit
    steps (inf elsewhere), and the STOP it called was within the stop distance."""
    from xgx.agents.registry import make_agent
    from xgx.envs.objectnav.env import ObjectNavEnv
    from xgx.eval.objectnav import run_episode
    from xgx.exploit.module import CALIBRATED_STOP_DISTANCE_M, ExploitConfig

    episodes, goals = ds.make_episodes("val", 1, 1, ds.SamplingRules(last_mile=True))
    path = tmp_path / "lastmile.json.gz"
    ds.save(path, ds.to_json(episodes, goals, "val", {"houses": 1}))
    env = ObjectNavEnv(dataset_path=str(path), camera="128x128", max_steps=60)
    env.reset(seed=0)
    record = run_episode(env, make_agent("exploit_lastmile", env), 0, keep_trace=True)
    env.close()
    trace = EpisodeTrace.from_json(record["trace"])
    assert len(trace.exploit_goal_distance_m) == len(trace.action)
    for phase, d in zip(trace.phase, trace.exploit_goal_distance_m, strict=True):
        assert math.isfinite(d) == (phase != "explore")
    assert "exploit" in trace.phase
    assert record["stopped_by"] == "exploit"
    cfg = ExploitConfig()
    table = CALIBRATED_STOP_DISTANCE_M[cfg.stop_measure]  # the defaults' table
    stop_m = table.get(record["object_category"], cfg.planner.stop_distance_m)
    # the STOP rule's distance (to the goal object's box) and the dead-end STOP's slack
    assert trace.exploit_goal_distance_m[-1] <= stop_m + cfg.planner.dead_end_stop_m
