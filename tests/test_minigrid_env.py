"""The MiniGrid adapter: aliases, spaces, and the fast view against MiniGrid's own gen_obs."""

from __future__ import annotations

import numpy as np
import pytest

from xgx.envs.minigrid import make_env, make_vector_env, resolve_env_id


def test_aliases_and_unknown_id() -> None:
    assert resolve_env_id("empty") == "MiniGrid-Empty-16x16-v0"
    assert resolve_env_id("fourrooms") == "MiniGrid-FourRooms-v0"
    assert resolve_env_id("lava") == "MiniGrid-LavaCrossingS9N1-v0"
    assert resolve_env_id("MiniGrid-DoorKey-5x5-v0") == "MiniGrid-DoorKey-5x5-v0"
    with pytest.raises(ValueError, match="unknown MiniGrid env 'nope'"):
        resolve_env_id("nope")


@pytest.mark.parametrize("name", ["empty", "fourrooms", "lava", "MiniGrid-DoorKey-8x8-v0"])
def test_fast_view_equals_minigrid_gen_obs(name: str) -> None:
    env = make_env(name)
    base = env.unwrapped
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=3)
    for _ in range(1500):
        reference = type(base).gen_obs(base)["image"]  # type: ignore[attr-defined]
        np.testing.assert_array_equal(obs["image"], reference)
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
        if terminated or truncated:
            obs, _ = env.reset(seed=int(rng.integers(10_000)))


def test_spaces_and_reward() -> None:
    env = make_env("empty")
    assert env.action_space.n == 3  # type: ignore[attr-defined]
    assert set(env.observation_space.keys()) == {"image"}  # type: ignore[attr-defined]
    assert make_env("empty", full_action_space=True).action_space.n == 7  # type: ignore[attr-defined]


def test_vector_env_returns_final_obs_on_episode_end() -> None:
    envs = make_vector_env("MiniGrid-Empty-5x5-v0", 2)
    envs.reset(seed=[0, 1])
    for _ in range(200):
        _, reward, terminated, truncated, info = envs.step(np.array([2, 1]))
        done = terminated | truncated
        if done.any():
            i = int(np.flatnonzero(done)[0])
            assert info["_final_obs"][i]
            assert info["final_obs"][i]["image"].shape == (7, 7, 3)
            if terminated[i]:
                assert 0 < reward[i] <= 1  # 1 - 0.9 * steps / max_steps
            return
    pytest.fail("no episode ended")
