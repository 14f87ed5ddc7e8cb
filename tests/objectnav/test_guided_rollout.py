"""The shared rollout loop on the real training envs (`xgx train`'s guided ObjectNav workers):
with `--mode xgx` and the goal in view the exploit module's actions are executed as teacher
steps; `--mode ppo` has none. Last-mile episodes (start 1.2-2.5 m from the goal, facing it)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from xgx.algo.rollout import Collector
from xgx.envs.objectnav import dataset as ds
from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.train.rl import POLICY_KEYS, _part_seconds, make_envs, wrapper_proposals
from xgx.train.rl_config import TrainConfig


@pytest.fixture(scope="module")
def last_mile(tmp_path_factory: pytest.TempPathFactory) -> str:
    episodes, goals = ds.make_episodes("val", 1, 2, ds.SamplingRules(last_mile=True))
    path = tmp_path_factory.mktemp("lastmile") / "lastmile.json.gz"
    ds.save(path, ds.to_json(episodes, goals, "val", {"houses": 1}))
    return str(path)


@pytest.mark.parametrize("mode", ["xgx", "ppo"])
def test_teacher_steps_only_in_xgx_mode_with_the_goal_in_view(last_mile: str, mode: str) -> None:
    cfg = TrainConfig(mode=mode)  # type: ignore[arg-type]
    cfg.env.dataset, cfg.env.camera = last_mile, "64x64"
    cfg.rollout.num_envs, cfg.rollout.vector = 2, "sync"
    envs, _ = make_envs(cfg, rank=0)
    torch.manual_seed(0)
    policy = build_objectnav_policy(PolicyConfig())
    obs, _ = envs.reset(seed=[0, 1])
    teacher = wrapper_proposals if mode == "xgx" else None
    collector = Collector.start(envs, obs, policy, 6, POLICY_KEYS, teacher)
    proposals, transitions = [], []
    for _ in range(6):  # step by step, to compare with what the workers proposed
        proposals.append(np.asarray(collector.obs["exploit_action"]).copy())
        transitions += collector.collect(1)
        collector.after_update(collector.finish(1))
        teacher_now = collector.storage.teacher[0].clone()
        actions = collector.storage.actions[0].clone()
        if mode == "xgx":
            assert torch.equal(teacher_now, torch.as_tensor(proposals[-1] >= 0))
            assert torch.equal(actions[teacher_now], torch.as_tensor(proposals[-1])[teacher_now])
        else:
            assert not teacher_now.any() and (proposals[-1] == -1).all()
    envs.close()
    proposed = np.stack(proposals) >= 0
    if mode == "xgx":
        assert proposed[0].all()  # facing the goal from 1.2-2.5 m: the switch fires at once
    # the workers' time by part (curve.csv): the guided wrapper's inside the envs' step
    parts = _part_seconds(collector.times, transitions, in_process=True)
    sim, exploit = parts["sim_seconds"], parts["exploit_seconds"]
    assert 0 < sim < sim + exploit <= parts["env_seconds"]
