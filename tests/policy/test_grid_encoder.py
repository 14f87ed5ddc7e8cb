"""MiniGrid's encoder: the one-hot planes `prepare` stores give the raw view's exact features."""

from __future__ import annotations

import torch

from xgx.policy.grid_encoder import GridEncoder


def test_prepared_planes_give_the_same_bits_as_the_raw_view() -> None:
    torch.manual_seed(0)
    encoder = GridEncoder()
    image = torch.randint(0, 11, (16, 7, 7, 3), dtype=torch.uint8)
    prepared = encoder.prepare({"image": image})
    assert prepared["planes"].shape == (16, 7, 7, 20)
    assert encoder.prepare(prepared) is prepared
    assert torch.equal(encoder({"image": image}), encoder(prepared))
