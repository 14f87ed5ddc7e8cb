"""Shared fixtures of the perception tests: tiny labelled frames and a tiny training config."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections.abc import Callable

import pytest

from xgx.perception.frames import FrameConfig, Frames, render_frames
from xgx.perception.model import ModelConfig
from xgx.perception.train import OptimConfig, TrainConfig

TINY_FRAMES = FrameConfig(
    houses=1, frames_per_house=4, width=32, height=32, object_fraction=1.0, distance_m=(0.5, 2.0)
)


def _tiny_config(steps: int, **optim: object) -> TrainConfig:
    return TrainConfig(
        frames=TINY_FRAMES,
        model=ModelConfig(widths=(8, 16, 16), groups=4),
        optim=OptimConfig(steps=steps, batch_size=4, lr=5e-3, warmup_steps=10, **optim),  # type: ignore[arg-type]
        eval_every=0,
        checkpoint_every=steps,
        tensorboard=False,
        progress=False,
    )


@pytest.fixture(scope="session")
def tiny_frames() -> Frames:
    """4 frames of training house 0, each aimed at an ObjectNav object, 32x32."""
    return render_frames(TINY_FRAMES, progress=False)


@pytest.fixture
def tiny_config() -> Callable[..., TrainConfig]:
    """`tiny_config(steps, **optim)`: a 32x32 network small enough to train in seconds."""
    return _tiny_config
