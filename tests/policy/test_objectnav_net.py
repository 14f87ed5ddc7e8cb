"""The ObjectNav explorer network: presets build and run with the paper's shapes."""

from __future__ import annotations

import pytest
import torch

from xgx.policy.objectnav_net import PRESETS, build_objectnav_policy


def batch(n: int, h: int, w: int) -> dict[str, torch.Tensor]:
    return {
        "rgb": torch.randint(0, 256, (n, h, w, 3), dtype=torch.uint8),
        "depth": torch.rand(n, h, w, 1) * 5,
        "objectgoal": torch.randint(0, 6, (n, 1)),
        "gps": torch.randn(n, 2),
        "compass": torch.rand(n, 1) * 6 - 3,
    }


@pytest.mark.parametrize("preset", ["paper", "cpu"])
def test_preset_forward_pass(preset: str) -> None:
    cfg = PRESETS[preset]()
    policy = build_objectnav_policy(cfg)
    n = 2
    h, w = (256, 256) if preset == "paper" else (96, 128)  # the cpu preset resizes its input
    actions, dist, values, hidden = policy.act(
        batch(n, h, w),
        policy.initial_hidden(n),
        torch.ones(n, dtype=torch.bool),
        torch.zeros(n, dtype=torch.long),
    )
    assert actions.shape == (n,) and values.shape == (n,)
    assert dist.logits.shape == (n, 6)
    assert hidden.shape == (n, cfg.num_layers, cfg.hidden_size)
    if preset == "paper":
        assert (cfg.num_layers, cfg.hidden_size) == (2, 2048)
        assert cfg.image_hw == (256, 256) and cfg.arch == "resnet50" and cfg.base_planes == 32


def test_cpu_preset_is_small() -> None:
    params = sum(p.numel() for p in build_objectnav_policy(PRESETS["cpu"]()).parameters())
    assert params < 2_000_000
