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


def test_prepared_observations_give_the_same_bits() -> None:
    """Rollouts store `policy.prepare(obs)` (the learner no longer resizes in every epoch): the
    network's outputs and gradients on prepared and raw batches are identical."""
    torch.manual_seed(0)
    policy = build_objectnav_policy(PRESETS["cpu"]())
    t, n = 3, 2
    flat = batch(t * n, 128, 128)
    raw = {k: v.reshape(t, n, *v.shape[1:]) for k, v in flat.items()}
    prepared = {k: v.reshape(t, n, *v.shape[1:]) for k, v in policy.prepare(flat).items()}
    assert prepared["image"].shape == (t, n, 4, 64, 64)
    assert policy.prepare(policy.prepare(batch(1, 64, 64)))["image"].shape == (1, 4, 64, 64)
    args = (policy.initial_hidden(n), torch.zeros(t, n, dtype=torch.bool), torch.zeros(t, n).long())
    outs = []
    for obs in (raw, prepared):
        policy.zero_grad()
        logp, entropy, values = policy.evaluate_actions(obs, *args, torch.ones(t, n).long())
        (logp.sum() + values.sum()).backward()
        outs.append([logp, values, *(p.grad.clone() for p in policy.parameters())])  # type: ignore[union-attr]
    assert all(torch.equal(a, b) for a, b in zip(*outs, strict=True))


def test_area_resize_by_an_integer_factor_is_interpolate() -> None:
    from torch.nn import functional as F

    from xgx.policy.objectnav_net import area_resize

    x = torch.rand(3, 4, 128, 256) * 10
    for hw in ((64, 128), (32, 64), (16, 32), (48, 96), (32, 128)):  # 2, 4, 8; 8/3, 4 x 2
        assert torch.equal(area_resize(x, hw), F.interpolate(x, size=hw, mode="area"))
    x = torch.rand(3, 4, 96, 96) * 10
    assert torch.equal(area_resize(x, (32, 32)), F.interpolate(x, size=(32, 32), mode="area"))
    assert area_resize(x, (96, 96)) is x


@pytest.mark.parametrize("values", ["random", "ties"])
def test_max_pool_gives_nn_max_pools_outputs_and_gradients(values: str) -> None:
    from torch import nn

    from xgx.policy.resnet import MaxPool2d

    g = torch.Generator().manual_seed(0)
    x = torch.randn(8, 16, 32, 31, generator=g)
    if values == "ties":  # ReLU outputs: many equal zeros in one window
        x = torch.randint(-2, 3, x.shape, generator=g).float().relu()
    weight = torch.randn(8, 16, 16, 16, generator=g)
    grads = []
    for pool in (nn.MaxPool2d(3, 2, 1), MaxPool2d(3, 2, 1)):
        xi = x.clone().requires_grad_()
        y = pool(xi)
        (y * weight).sum().backward()
        grads.append((y.detach(), xi.grad))
    assert torch.equal(grads[0][0], grads[1][0]) and torch.equal(grads[0][1], grads[1][1])
    assert grads[1][1] is not None and grads[1][1].is_contiguous()
