"""The run folder every trainer (and `xgx eval`) writes: one layout, one lock, atomic records.

Layout (STYLE "Logging and artefacts"):

    RUN/config.yaml           the effective config (nested, as the YAML configs)
    RUN/ckpt/ckpt_{tag}.pt    one per save; tag = the progress counter (frames for the RL and
                              MiniGrid trainers, updates for IL, steps for the segmenter)
    RUN/latest.pt             the newest checkpoint (`xgx.utils.checkpoint.checkpoint_state`:
                              kind, version, config, model, optimizer, step, frames, rng)
    RUN/curve.csv, summary.json / result.json, events.out.tfevents.*
    RUN/run.lock              the owning process while it runs

Rules. `RunDir.open` refuses an existing non-empty folder unless the run resumes (`--resume`,
plain or with a checkpoint path) or starts over (`--overwrite`, which empties it first). The
lock file holds the owner's pid and process start time; a second process is refused with one
line while that process lives, and a lock left by a dead process is taken over (an `flock` on the
file arbitrates two processes racing for it). Every record is written to a temporary name and
renamed into place, so a reader or a killed writer never sees half a file. Under torchrun only
rank 0 owns the folder (`owner=False` elsewhere: no lock, no writes). TensorBoard tags and the
progress line are `xgx.utils.runlog`'s; signals and child processes `xgx.utils.procs`'.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from xgx.utils.checkpoint import (
    CheckpointError,
    intact_checkpoints,
    plain,
    read_checkpoint,
    write_checkpoint,
)
from xgx.utils.config import RESUME_LATEST
from xgx.utils.procs import pid_alive, process_start_time

LOCK_NAME = "run.lock"
LATEST = "latest.pt"


class RunDirError(ValueError):
    """A run folder that cannot be used as asked; the message is one line."""


# ------------------------------------------------------------------------------ atomic records


def write_atomic(path: str | os.PathLike[str], data: str | bytes) -> Path:
    """Write `data` to `path` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)
    return path


def write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    return write_atomic(path, json.dumps(obj, indent=2) + "\n")


def write_yaml(path: str | os.PathLike[str], obj: Any) -> Path:
    return write_atomic(path, yaml.safe_dump(plain(obj), sort_keys=False))


def write_csv(
    path: str | os.PathLike[str],
    rows: Sequence[dict[str, Any]],
    fields: Sequence[str] | None = None,
) -> Path:
    """One row per dict; columns `fields` (others ignored), or every key in order of first use."""
    keys: list[str] = list(fields) if fields is not None else []
    if fields is None:
        for row in rows:
            keys += [k for k in row if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    return write_atomic(path, buf.getvalue())


def append_line(f: Any, line: str) -> None:
    """Append one line to an open file and push it to disk: a reader (or a resumed run) sees
    whole lines only, and at most the last one cut short by a kill (`read_jsonl` drops it)."""
    f.write(line.rstrip("\n") + "\n")
    f.flush()
    os.fsync(f.fileno())


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """The complete records of a JSONL file (a last line cut short by a kill is dropped)."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text().splitlines(keepends=True):
        if not line.endswith("\n"):
            break
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return records


# ------------------------------------------------------------------------------ the lock


class RunLock:
    """`DIR/run.lock`: the pid and start time of the process that owns the folder."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / LOCK_NAME
        self._fd: int | None = None

    @staticmethod
    def holder(path: Path) -> tuple[int, str | None] | None:
        try:
            parts = path.read_text().split()
            return int(parts[0]), (parts[1] if len(parts) > 1 else None)
        except (OSError, ValueError, IndexError):
            return None

    def acquire(self) -> None:
        for _ in range(10):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                self._refuse(self.holder(self.path))
            # the file may have been removed (released) between open and flock: retry on the new
            if os.fstat(fd).st_ino != _inode(self.path):
                os.close(fd)
                continue
            held = self.holder(self.path)
            if held is not None and held[0] != os.getpid() and pid_alive(*held):
                os.close(fd)
                self._refuse(held)
            # free, or left by a dead process: ours now
            me = f"{os.getpid()} {process_start_time(os.getpid()) or '-'}\n".encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, me, 0)
            os.fsync(fd)
            self._fd = fd
            return
        raise RunDirError(f"could not lock {self.path}")

    def _refuse(self, held: tuple[int, str | None] | None) -> None:
        who = f"process {held[0]}" if held else "another process"
        raise RunDirError(
            f"{self.path.parent} is in use by {who} (lock file {self.path}); "
            "wait for it to finish or stop it"
        )

    def release(self) -> None:
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self._fd)
        self._fd = None


def _inode(path: Path) -> int | None:
    try:
        return os.stat(path).st_ino
    except OSError:
        return None


# ------------------------------------------------------------------------------ the folder


class RunDir:
    """A run folder opened by a trainer; see the module docstring. Use as a context manager (the
    lock is released on exit), or call `close()`."""

    def __init__(self, path: Path, resume: str | None, owner: bool) -> None:
        self.path = path
        self.resume = resume
        self.owner = owner
        self._lock: RunLock | None = None

    @classmethod
    def open(
        cls,
        path: str | os.PathLike[str],
        resume: str | bool | None = None,
        overwrite: bool = False,
        owner: bool = True,
        locked_by_caller: bool = False,
    ) -> RunDir:
        """Claim `path` for a run. `resume`: None/False (a new run), True or "latest" (this
        folder's latest.pt) or a checkpoint path. Refuses (RunDirError) a non-empty folder
        without resume/overwrite, both at once, and a folder locked by a live process.
        `owner=False`: another process (torchrun's rank 0) owns it, nothing is written;
        `locked_by_caller`: the parent process that holds the lock passed the folder on."""
        resume = RESUME_LATEST if resume is True else (resume or None)
        if resume and overwrite:
            raise RunDirError("--resume and --overwrite exclude each other: choose one")
        run = cls(Path(path), resume, owner)
        if not owner:
            return run
        run.path.mkdir(parents=True, exist_ok=True)
        if not locked_by_caller:
            run._lock = RunLock(run.path)
            run._lock.acquire()
        try:
            others = [p for p in run.path.iterdir() if p.name != LOCK_NAME]
            if others and resume is None:
                if not overwrite:
                    raise RunDirError(
                        f"{run.path} already holds a run ({len(others)} entries): pass --resume "
                        "to continue it or --overwrite to start over"
                    )
                for p in others:
                    shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        except BaseException:
            run.close()
            raise
        return run

    def close(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self) -> RunDir:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- resume

    def resume_checkpoint(self) -> Path | None:
        """The checkpoint to resume from, or None for a fresh start (no resume asked, or a
        plain `--resume` in a folder that has no checkpoint yet)."""
        if self.resume is None:
            return None
        if self.resume != RESUME_LATEST:
            path = Path(self.resume)
            if not path.exists():
                raise CheckpointError(f"checkpoint {path} does not exist")
            return path
        latest = self.path / LATEST
        if latest.exists() or any((self.path / "ckpt").glob("ckpt_*.pt")):
            return latest  # (a missing latest.pt beside checkpoints: load_resume names them)
        return None

    def load_resume(self, required: set[str] | frozenset[str] = frozenset()) -> dict[str, Any]:
        """Read the checkpoint `resume_checkpoint()` names; a corrupt one is a one-line error
        naming the newest intact `ckpt/ckpt_*.pt` to resume from instead."""
        path = self.resume_checkpoint()
        assert path is not None
        try:
            return read_checkpoint(path, required)
        except CheckpointError as exc:
            good = next(iter(intact_checkpoints(self.path, required, exclude=path)), None)
            hint = (
                f"; the newest intact checkpoint is {good}: pass --resume {good}"
                if good is not None
                else f"; no intact checkpoint in {self.path / 'ckpt'}"
            )
            raise CheckpointError(f"{exc}{hint}") from exc

    # ---------------------------------------------------------------- records

    def write_config(self, config: dict[str, Any]) -> None:
        if self.owner:
            write_yaml(self.path / "config.yaml", config)

    def write_json(self, name: str, obj: Any) -> None:
        if self.owner:
            write_json(self.path / name, obj)

    def write_curve(
        self, rows: Sequence[dict[str, Any]], fields: Sequence[str] | None = None
    ) -> None:
        if self.owner:
            write_csv(self.path / "curve.csv", rows, fields)

    def save(self, state: dict[str, Any], tag: int) -> Path | None:
        """`ckpt/ckpt_{tag}.pt` and `latest.pt`, each written atomically (owner only)."""
        return write_checkpoint(self.path, state, tag) if self.owner else None

    def tensorboard(self, purge_step: int | None = None) -> Any:
        """A SummaryWriter on the folder (owner only, else None); a resumed run passes the step
        it resumes at, so that events a killed run wrote after its checkpoint are dropped."""
        if not self.owner:
            return None
        from torch.utils.tensorboard import SummaryWriter

        return SummaryWriter(str(self.path), purge_step=purge_step)
