"""Checkpoint files shared by every trainer: atomic writes and one-line errors on bad files.

A run folder holds `ckpt/ckpt_{tag}.pt` (one per save) and `latest.pt` (the newest). Each file is
written to a temporary name and renamed, so a process killed mid-write (SIGKILL, power loss)
leaves the previous checkpoint intact: a resumed run loses at most one checkpoint interval.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used; the message names the file and the problem."""


def _atomic_save(state: dict[str, Any], path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    tmp.replace(path)


def write_checkpoint(run_dir: Path, state: dict[str, Any], tag: int | str) -> Path:
    """Write `state` as `run_dir/ckpt/ckpt_{tag}.pt` and `run_dir/latest.pt`, each atomically."""
    (run_dir / "ckpt").mkdir(parents=True, exist_ok=True)
    path = run_dir / "ckpt" / f"ckpt_{tag}.pt"
    _atomic_save(state, path)
    _atomic_save(state, run_dir / "latest.pt")
    return path


def read_checkpoint(
    path: Path, required: set[str] | frozenset[str] = frozenset()
) -> dict[str, Any]:
    """Load a checkpoint; `CheckpointError` (one line) if it is unreadable or lacks `required`."""
    if not Path(path).exists():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises several types for a corrupt file
        raise CheckpointError(
            f"checkpoint {path} is unreadable ({type(exc).__name__}: {str(exc).splitlines()[0]})"
        ) from exc
    if not isinstance(state, dict):
        raise CheckpointError(f"checkpoint {path} holds a {type(state).__name__}, not a dict")
    missing = set(required) - set(state)
    if missing:
        raise CheckpointError(f"checkpoint {path} lacks {sorted(missing)}")
    return state
