"""The Gymnasium contract of xgx/ObjectNav-v0: spaces, sensors, determinism, errors, success."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import xgx.envs.objectnav  # noqa: F401  (registers the id)
from xgx.agents.registry import make_agent
from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.envs.objectnav.house import generate_house

STOP, FORWARD, LEFT, RIGHT, UP, DOWN = range(6)


@pytest.fixture(scope="module")
def env(small_dataset: str) -> ObjectNavEnv:
    e = gym.make("xgx/ObjectNav-v0", dataset_path=small_dataset, camera="128")
    yield e.unwrapped
    e.close()


def test_check_env(env: ObjectNavEnv) -> None:
    check_env(env, skip_render_check=True)


def test_observation_contract(env: ObjectNavEnv) -> None:
    obs, info = env.reset(seed=0)
    assert obs["rgb"].dtype == np.uint8 and obs["rgb"].shape == (128, 128, 3)
    assert obs["depth"].dtype == np.float32 and obs["depth"].shape == (128, 128, 1)
    assert (
        obs["semantic"].dtype == np.int32
        and obs["semantic"].min() >= -1
        and obs["semantic"].max() <= 5
    )
    assert obs["objectgoal"].dtype == np.int64 and obs["objectgoal"][0] == env.episode.category_id
    assert np.allclose(obs["gps"], 0) and np.allclose(obs["compass"], 0)
    assert info["distance_to_goal"] == pytest.approx(env.episode.geodesic_distance, abs=1e-3)
    cam = env.camera
    assert (cam.width, cam.height, cam.height_m) == (128, 128, 0.88)
    assert cam.fx == pytest.approx(64 / math.tan(math.radians(79) / 2))


def test_gps_compass_follow_habitat(env: ObjectNavEnv) -> None:
    env.reset(seed=0)
    # find a free direction, then: forward 0.25 m -> gps [0.25, 0]; turn left -> compass +30 deg
    for _ in range(12):
        obs, *_, info = env.step(FORWARD)
        if not info["collided"]:
            break
        env.step(LEFT)
    assert not info["collided"]
    yaw0, yaw = env.start_pose.yaw_rad, env.pose.yaw_rad
    turned = (yaw - yaw0 + math.pi) % (2 * math.pi) - math.pi
    assert obs["gps"][0] == pytest.approx(0.25 * math.cos(turned), abs=1e-5)
    assert obs["gps"][1] == pytest.approx(-0.25 * math.sin(turned), abs=1e-5)
    before = float(obs["compass"][0])
    obs, *_ = env.step(LEFT)
    assert float(obs["compass"][0]) == pytest.approx(
        ((before + math.radians(30) + math.pi) % (2 * math.pi)) - math.pi, abs=1e-5
    )
    tilt = env.pose.tilt_rad
    env.step(UP)
    assert env.pose.tilt_rad == pytest.approx(tilt + math.radians(30))


def test_same_seed_same_house_and_observations(small_dataset: str) -> None:
    assert generate_house(1000001) == generate_house(1000001)
    assert generate_house(1000001) != generate_house(1000002)
    runs = []
    for _ in range(2):
        e = ObjectNavEnv(dataset_path=small_dataset, camera="128")
        obs, _ = e.reset(seed=3)
        frames = [obs]
        for a in [FORWARD, LEFT, FORWARD, DOWN, RIGHT, FORWARD]:
            frames.append(e.step(a)[0])
        runs.append(frames)
        e.close()
    for a, b in zip(*runs, strict=True):
        for key in a:
            assert np.array_equal(a[key], b[key]), key


def test_truncation_and_step_after_end(small_dataset: str) -> None:
    e = ObjectNavEnv(dataset_path=small_dataset, camera="128", max_steps=3)
    e.reset(seed=0)
    out = [e.step(LEFT) for _ in range(3)]
    assert [o[3] for o in out] == [False, False, True] and not any(o[2] for o in out)
    assert out[-1][4]["metrics"]["success"] == 0.0 and out[-1][4]["metrics"]["num_steps"] == 3
    with pytest.raises(RuntimeError):
        e.step(LEFT)
    with pytest.raises(ValueError, match="unknown action"):
        e.reset()
        e.step(9)
    e.close()


def test_shortest_path_agent_succeeds_with_reward(env: ObjectNavEnv) -> None:
    agent = make_agent("shortest_path", env)
    for index in range(3):
        obs, _ = env.reset(options={"episode_index": index})
        agent.reset()
        for _ in range(500):
            obs, reward, terminated, truncated, info = env.step(agent.act(obs))
            if terminated or truncated:
                break
        m = info["metrics"]
        assert terminated and reward == 1.0 and m["success"] == 1.0
        assert m["spl"] > 0.8 and m["distance_to_goal"] <= 0.1
        assert 0.0 < m["coverage"] <= 1.0


def test_clear_errors(env: ObjectNavEnv, small_dataset: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    ep = env.episodes[0]
    with pytest.raises(ValueError, match="unknown object category 'sink'"):
        env.reset(options={"episode": dataclasses.replace(ep, object_category="sink")})
    scene = env.scene
    assert scene is not None
    inside = next(o for o in scene.house.objects if o.obstacle).footprint.center
    with pytest.raises(ValueError, match="not navigable"):
        env.reset(
            options={
                "episode": dataclasses.replace(
                    ep,
                    scene_seed=scene.house.seed,
                    scene_id=scene.house.scene_id,
                    start_position=(*inside, 0.0),
                )
            }
        )
    bad = tmp_path / "bad.json.gz"
    bad.write_bytes(b"not gzip")
    with pytest.raises(ds.DatasetError, match="cannot read"):
        ObjectNavEnv(dataset_path=str(bad))
