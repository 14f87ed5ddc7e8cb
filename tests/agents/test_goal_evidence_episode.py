"""Goal evidence on rendered last-mile episodes: with ground-truth masks (the `semantic`
observation, or `GroundTruthSegmenter` through the segmenter interface) the agent's actions and
phases are the same, step for step, with and without the evidence; with probabilities the
switch waits for a second frame and the agent still succeeds."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from typing import Any

import numpy as np
import pytest

from xgx.agents.composite import CompositeAgent, exploit_lastmile, with_segmenter
from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.perception.segmenter import GroundTruthSegmenter

MAX_STEPS = 60


@pytest.fixture(scope="module")
def env() -> Any:
    episodes, _ = ds.make_episodes("val", 2, 2, ds.SamplingRules(last_mile=True))
    e = ObjectNavEnv(episodes=episodes, camera="64x64", compute_coverage=False)
    yield e
    e.close()


def episode(env: Any, agent: CompositeAgent, index: int) -> tuple[list[int], list[str], float]:
    """Actions, phases and the last reward of episode `index` (at most `MAX_STEPS` steps)."""
    obs, _ = env.reset(seed=0, options={"episode_index": index})
    agent.reset()
    actions = []
    reward = 0.0
    for _ in range(MAX_STEPS):
        action = agent.act(obs)
        actions.append(action)
        obs, reward, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    return actions, list(agent.log.phases), float(reward)


class SoftGroundTruth:
    """Probabilities from the ground truth: 0.9 on goal pixels, 0.05 elsewhere."""

    def __init__(self, env: Any) -> None:
        self.gt = GroundTruthSegmenter(env)

    def goal_probability(self, rgb: np.ndarray, depth: np.ndarray, goal: int) -> np.ndarray:
        return np.where(self.gt.predict(rgb, depth) == goal, 0.9, 0.05).astype(np.float32)

    def predict(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        return self.gt.predict(rgb, depth)


@pytest.mark.parametrize("index", range(4))
def test_ground_truth_episode_is_the_same_with_and_without_goal_evidence(
    env: Any, index: int
) -> None:
    without = episode(env, exploit_lastmile(env, goal_evidence=False), index)
    assert "exploit" in without[1]  # the episode reaches the exploit phase
    assert episode(env, exploit_lastmile(env), index) == without
    gt = with_segmenter(exploit_lastmile(env), GroundTruthSegmenter(env))
    assert episode(env, gt, index) == without
    assert not gt.evidence.active  # certain labels never touch the evidence


@pytest.mark.parametrize("index", range(4))
def test_probabilities_confirm_on_the_second_frame_and_the_agent_still_succeeds(
    env: Any, index: int
) -> None:
    actions, phases, reward = episode(
        env, with_segmenter(exploit_lastmile(env), SoftGroundTruth(env)), index
    )
    _, gt_phases, gt_reward = episode(env, exploit_lastmile(env), index)
    assert gt_reward == 1.0
    # logit(0.9) = 2.2 per frame: the first frame never confirms, the second does (a goal seen
    # beyond delta on the first frame is confirmed when the agent comes near)
    first, gt_first = phases.index("exploit"), gt_phases.index("exploit")
    assert first >= 1 and first <= gt_first + 1
    assert reward == 1.0 and actions[-1] == 0
