"""What every trainer writes beside its checkpoints: the per-update curve as CSV, and a
TensorBoard writer (imported lazily: TensorBoard is slow to import)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def write_curve(
    path: Path, curve: list[dict[str, float]], fields: Sequence[str] | None = None
) -> None:
    """One row per update; columns `fields` (others ignored), or every key in order of first use."""
    keys: list[str] = list(fields) if fields is not None else []
    if fields is None:
        for row in curve:
            keys += [k for k in row if k not in keys]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(curve)


def tensorboard_writer(run_dir: Path) -> Any:
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(run_dir))
