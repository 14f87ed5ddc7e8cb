"""Where a new `xgx train` run's critic head starts (`StartConfig.critic_init`): behaviour cloning
never trains it, so from an `xgx il` checkpoint it is zeroed (every value 0) unless asked to keep
it; from an `xgx train` checkpoint it is kept."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import pytest
import torch

from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.train.il_config import CHECKPOINT_KIND as IL_KIND
from xgx.train.rl_config import CHECKPOINT_KIND as RL_KIND
from xgx.train.rl_config import TrainConfig
from xgx.train.rl_start import load_start


def _checkpoint(tmp_path: Path, kind: str) -> Path:
    pcfg = PolicyConfig(image_hw=(32, 32), hidden_size=16)
    torch.manual_seed(0)
    policy = build_objectnav_policy(pcfg)
    with torch.no_grad():
        policy.critic.bias.fill_(0.7)
    path = tmp_path / f"{kind}.pt"
    state = {"kind": kind, "model": policy.state_dict(), "policy_config": asdict(pcfg)}
    torch.save(state, path)
    return path


def _critic(path: Path, critic_init: str) -> tuple[torch.Tensor, torch.Tensor]:
    cfg = TrainConfig(stop_owner="explorer")  # the hand-made checkpoints record no ownership
    cfg.start.il_checkpoint = str(path)
    cfg.start.critic_init = critic_init  # type: ignore[assignment]
    policy, _ = load_start(cfg)
    return policy.critic.weight.detach(), policy.critic.bias.detach()


@pytest.mark.parametrize(
    ("kind", "critic_init", "zeroed"),
    [
        (IL_KIND, "auto", True),
        (RL_KIND, "auto", False),
        (IL_KIND, "checkpoint", False),
        (RL_KIND, "zero", True),
    ],
)
def test_critic_head_of_a_new_run(
    tmp_path: Path, kind: str, critic_init: str, zeroed: bool
) -> None:
    weight, bias = _critic(_checkpoint(tmp_path, kind), critic_init)
    if zeroed:
        assert torch.count_nonzero(weight) == 0 and torch.count_nonzero(bias) == 0
    else:
        assert torch.count_nonzero(weight) > 0 and float(bias) == pytest.approx(0.7)
