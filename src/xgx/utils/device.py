"""Where models and learners run: `--device auto|cpu|cuda` of every training and evaluation
command. `auto` is CUDA when torch sees a GPU, else the CPU; `cuda` without one is refused in one
line (a `ValueError`, which `xgx.cli` reports as `xgx COMMAND: message`) before anything runs.
Under torchrun each process takes the GPU of its `LOCAL_RANK`. Environments, the exploit module
and action sampling stay on the CPU whatever the device; checkpoints hold CPU tensors.
"""

from __future__ import annotations

import os
from typing import Literal

import torch

Device = Literal["auto", "cpu", "cuda"]
"""the choices of `--device`"""


def resolve_device(name: str) -> torch.device:
    """The torch device `name` ('auto', 'cpu' or 'cuda') means on this machine and process."""
    if name not in ("auto", "cpu", "cuda"):
        raise ValueError(f"--device {name!r}: use auto, cpu or cuda")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise ValueError(
            f"--device cuda: torch {torch.__version__} sees no CUDA GPU here; use --device cpu "
            "(or auto)"
        )
    local = int(os.environ.get("LOCAL_RANK", "0"))
    return torch.device("cuda", local % torch.cuda.device_count())
