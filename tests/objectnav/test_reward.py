"""`xgx train --reward`: the paper's sparse success reward, and `spl`, which pays a successful
episode's SPL at its end instead of 1 (0 for every other step and for failures)."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import pytest

from xgx.agents.registry import make_agent
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.envs.objectnav.reward import Reward, SPLReward, with_reward
from xgx.train.rl import _make_env
from xgx.train.rl_config import EnvConfig, TrainConfig

STOP, FORWARD, LEFT = 0, 1, 2


def run_episode(
    env: gym.Env[Any, Any], agent: Any | None, index: int
) -> list[tuple[float, dict[str, Any]]]:
    """(reward, info) of every step of episode `index`: the shortest-path agent's actions, or
    (no agent) a turn then STOP where the episode starts (a failure)."""
    obs, _ = env.reset(options={"episode_index": index})
    if agent is not None:
        agent.reset()
    out = []
    for t in range(500):
        action = agent.act(obs) if agent is not None else (LEFT if t == 0 else STOP)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((float(reward), info))
        if terminated or truncated:
            break
    return out


@pytest.fixture(scope="module")
def env(small_dataset: str) -> Iterator[ObjectNavEnv]:
    e = ObjectNavEnv(dataset_path=small_dataset, camera="32x32")
    yield e
    e.close()


def test_spl_reward_pays_the_episodes_spl_at_success_and_nothing_else(env: ObjectNavEnv) -> None:
    agent = make_agent("shortest_path", env)
    shaped = SPLReward(env)
    for index in range(2):
        steps = run_episode(shaped, agent, index)
        rewards = [r for r, _ in steps]
        metrics = steps[-1][1]["metrics"]
        assert metrics["success"] == 1.0 and 0.0 < metrics["spl"] < 1.0
        assert rewards[-1] == metrics["spl"]  # graded, not the env's 1
        assert all(r == 0.0 for r in rewards[:-1])
    failed = run_episode(shaped, None, 0)
    assert failed[-1][1]["metrics"]["success"] == 0.0
    assert [r for r, _ in failed] == [0.0, 0.0]


def test_success_reward_is_the_env_itself_and_other_names_are_refused(env: ObjectNavEnv) -> None:
    assert with_reward(env, "success") is env
    assert isinstance(with_reward(env, "spl"), SPLReward)
    with pytest.raises(ValueError, match="reward must be one of success, spl; got 'coverage'"):
        with_reward(env, "coverage")  # type: ignore[arg-type]


def test_the_training_envs_pay_the_configured_reward(small_dataset: str) -> None:
    def wrappers(reward: Reward) -> list[type]:
        cfg = TrainConfig()
        cfg = dataclasses.replace(
            cfg,
            env=dataclasses.replace(
                EnvConfig(), dataset=small_dataset, camera="32x32", reward=reward
            ),
            rollout=dataclasses.replace(cfg.rollout, vector="sync"),  # built in this process
        )
        e, kinds = _make_env(cfg, parent_pid=os.getpid())(), []
        while isinstance(e, gym.Wrapper):
            kinds.append(type(e))
            e = e.env
        e.close()
        return kinds

    assert SPLReward in wrappers("spl")
    assert SPLReward not in wrappers("success")
