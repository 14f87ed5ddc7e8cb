"""Long checks (`make test-slow`): the rendered task end to end with the oracle agent."""

from __future__ import annotations

import pytest

from xgx.agents.registry import make_agent
from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.eval.objectnav import evaluate, summarize


@pytest.mark.slow
def test_shortest_path_through_the_rendered_env(tmp_path) -> None:  # type: ignore[no-untyped-def]
    episodes, goals = ds.make_episodes("val", 25, 2, ds.SamplingRules(), first_house=1_000_500)
    env = ObjectNavEnv(episodes=episodes, camera="128")
    agent = make_agent("shortest_path", env)
    summary = summarize(evaluate(env, agent, list(range(len(episodes)))))
    env.close()
    assert summary["success"] >= 0.99 and summary["spl"] >= 0.95
    assert summary["scov"] >= 0.99
