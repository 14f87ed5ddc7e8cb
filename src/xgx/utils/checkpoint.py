"""Checkpoint files shared by every trainer: atomic writes, one-line errors on bad files, the
keys every checkpoint holds (with the random streams), and what a resumed run may not change.

A run folder holds `ckpt/ckpt_{tag}.pt` (one per save) and `latest.pt` (the newest). Each file is
written to a temporary name and renamed, so a process killed mid-write (SIGKILL, power loss)
leaves the previous checkpoint intact: a resumed run loses at most one checkpoint interval.
"""

from __future__ import annotations

import copy
import os
import random
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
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


def checkpoint_tag(path: Path) -> int:
    m = re.fullmatch(r"ckpt_(\d+)\.pt", path.name)
    return int(m.group(1)) if m else -1


def intact_checkpoints(
    run_dir: Path,
    required: set[str] | frozenset[str] = frozenset(),
    exclude: Path | None = None,
) -> Iterator[Path]:
    """The folder's `ckpt/ckpt_*.pt` that load, newest (largest tag) first (lazily)."""
    files = sorted((run_dir / "ckpt").glob("ckpt_*.pt"), key=checkpoint_tag, reverse=True)
    for p in files:
        if exclude is not None and p.resolve() == Path(exclude).resolve():
            continue
        try:
            read_checkpoint(p, required)
        except CheckpointError:
            continue
        yield p


def rng_state() -> dict[str, Any]:
    """The global random streams: python, numpy, torch (and CUDA's, when present)."""
    state = {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what `rng_state` returned (streams missing from an old checkpoint are left)."""
    if "python" in state:
        random.setstate(state["python"])
    if "numpy" in state:
        np.random.set_state(state["numpy"])
    if "torch" in state:
        torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def checkpoint_state(
    kind: str,
    version: str,
    config: dict[str, Any],
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    step: int,
    frames: int,
    **extra: Any,
) -> dict[str, Any]:
    """The keys every trainer's checkpoint holds, plus its own `extra` ones; tensors on the CPU
    whatever the device they were trained on (optimiser state included: `load_state_dict`
    moves it to its parameters' device)."""
    return on_cpu(
        {
            "kind": kind,
            "version": version,
            "config": config,
            "model": model.state_dict(),
            "optimizer": optimizer.state_dict(),
            "step": step,
            "frames": frames,
            "rng": rng_state(),
            **extra,
        }
    )


def on_cpu(obj: Any) -> Any:
    """`obj` with every tensor in it (through dicts, lists and tuples) on the CPU. What holds no
    other device's tensor is returned as it is (a CPU run's checkpoint is unchanged); a copied
    dict keeps its type and attributes (a state dict's `_metadata`)."""
    if isinstance(obj, torch.Tensor):
        return obj.cpu()
    if isinstance(obj, dict):
        items = {k: on_cpu(v) for k, v in obj.items()}
        if all(items[k] is v for k, v in obj.items()):
            return obj
        out = copy.copy(obj)
        out.update(items)
        return out
    if isinstance(obj, list | tuple) and not hasattr(obj, "_fields"):
        values = [on_cpu(v) for v in obj]
        if all(a is b for a, b in zip(values, obj, strict=True)):
            return obj
        return type(obj)(values)
    return obj


def fixed_on_resume(
    saved: dict[str, Any], now: dict[str, Any], names: Sequence[str], source: str
) -> None:
    """`CheckpointError` naming each setting in `names` whose value differs between the
    checkpoint's config and this run's (nested or flat dicts: a name is looked up in any group,
    so old flat configs compare with grouped ones; a setting the checkpoint lacks passes)."""
    changed = []
    for name in names:
        old, new = _find(saved, name), _find(now, name)
        if old is not _MISSING and plain(old) != plain(None if new is _MISSING else new):
            changed.append(f"{name} (checkpoint {old!r}, now {new!r})")
    if changed:
        raise CheckpointError(
            f"cannot resume {source} with a changed {', '.join(changed)}: restore it or start over"
        )


_MISSING = object()


def _find(d: dict[str, Any], name: str) -> Any:
    """The value of setting `name` in a (nested) config dict, or _MISSING."""
    if name in d:
        return d[name]
    for value in d.values():
        if isinstance(value, dict):
            found = _find(value, name)
            if found is not _MISSING:
                return found
    return _MISSING


def leaves(d: dict[str, Any]) -> dict[str, Any]:
    """{"a": {"b": 1}, "c": 2} -> {"b": 1, "c": 2}: a grouped config by its settings' names
    (unique across groups), so that old flat configs compare with grouped ones."""
    out: dict[str, Any] = {}
    for key, value in d.items():
        if isinstance(value, dict):
            out.update(leaves(value))
        else:
            out[key] = value
    return out


def plain(obj: Any) -> Any:
    """Tuples as lists, Paths as strings: what `yaml.safe_dump` writes and reads back."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj
