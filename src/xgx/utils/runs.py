"""The run folder every trainer (and `xgx eval`) writes: one layout, one lock, atomic records.

Layout (STYLE "Logging and artefacts"):

    RUN/config.yaml           the effective config (nested, as the YAML configs)
    RUN/ckpt/ckpt_{tag}.pt    one per save; tag = the progress counter (frames for the RL and
                              MiniGrid trainers, updates for IL, steps for the segmenter)
    RUN/latest.pt             the newest checkpoint: kind, version, config, model, optimizer,
                              step, frames, rng (python, numpy, torch) and the trainer's extras
    RUN/curve.csv, summary.json / result.json, events.out.tfevents.*
    RUN/run.lock              the owning process while it runs

Rules. `RunDir.open` refuses an existing non-empty folder unless the run resumes (`--resume`,
plain or with a checkpoint path) or starts over (`--overwrite`, which empties it first). The
lock file holds the owner's pid and process start time; a second process is refused with one
line while that process lives, and a lock left by a dead process is taken over (an `flock` on the
file arbitrates two processes racing for it). Every record is written to a temporary name and
renamed into place, so a reader or a killed writer never sees half a file. Under torchrun only
rank 0 owns the folder (`owner=False` elsewhere: no lock, no writes).

TensorBoard tags come in four families, by what a value measures (`tag`): `charts/` what the
agent achieves in its training episodes (returns, success, teacher fraction), `losses/` the
optimisation's statistics (the PPO and BC losses, KL, clip fraction, gradient norm),
`eval/` held-out measurements (keys `eval_*`, `val_*`), `train/` throughput and schedule
(steps/s, seconds, learning rates).

SIGINT and SIGTERM (`stop_on_signals`) only set a flag; the trainer's loop saves a checkpoint and
raises `Interrupted`, which the command prints as one line. Child processes call
`die_with_parent` so that they end with their parent even when it is killed with SIGKILL.
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import fcntl
import io
import json
import os
import random
import re
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from xgx.utils.checkpoint import CheckpointError, read_checkpoint, write_checkpoint
from xgx.utils.config import RESUME_LATEST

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
    return write_atomic(path, yaml.safe_dump(_plain(obj), sort_keys=False))


def _plain(obj: Any) -> Any:
    """Tuples as lists, Paths as strings: what `yaml.safe_dump` writes and reads back."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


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


def process_start_time(pid: int) -> str | None:
    """The kernel's start time of `pid` (Linux /proc), to tell a reused pid from its owner."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def pid_alive(pid: int, start_time: str | None = None) -> bool:
    """Whether process `pid` runs (and, if known, is the one that started at `start_time`); a
    zombie (dead, not yet reaped by its parent) does not."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # alive, another user's
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return True  # no /proc: os.kill said it exists
    return stat[0] != "Z" and (start_time is None or stat[19] == start_time)


def descendants(pid: int) -> list[int]:
    """The processes started by `pid`, and by those, ... (Linux /proc; empty elsewhere): what
    must not outlive it."""
    parents: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        parents.setdefault(ppid, []).append(int(stat.parent.name))
    found, frontier = [], [pid]
    while frontier:
        for child in parents.get(frontier.pop(), []):
            found.append(child)
            frontier.append(child)
    return found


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


# ------------------------------------------------------------------------------ checkpoints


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
    """The keys every trainer's checkpoint holds, plus its own `extra` ones."""
    return {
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


def fixed_on_resume(
    saved: dict[str, Any], now: dict[str, Any], names: Sequence[str], source: str
) -> None:
    """`CheckpointError` naming each setting in `names` whose value differs between the
    checkpoint's config and this run's (nested or flat dicts: a name is looked up in any group,
    so old flat configs compare with grouped ones; a setting the checkpoint lacks passes)."""
    changed = []
    for name in names:
        old, new = _find(saved, name), _find(now, name)
        if old is not _MISSING and _plain(old) != _plain(None if new is _MISSING else new):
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


# ------------------------------------------------------------------------------ TensorBoard

LOSS_KEYS = frozenset(
    {
        "loss",
        "policy_loss",
        "value_loss",
        "entropy",
        "approx_kl",
        "clipfrac",
        "explained_variance",
        "grad_norm",
        "ratio_max",
        "cross_entropy",
        "accuracy",
        "inflection_accuracy",
    }
)
CHART_KEYS = frozenset({"train_return", "episodes", "teacher_fraction", "window_full"})


def tag(key: str) -> str:
    """The TensorBoard tag of a curve column (the four families of the module docstring)."""
    if key.startswith("eval_"):
        return f"eval/{key[5:]}"
    if key.startswith("val_"):
        return f"eval/{key}"
    if key in LOSS_KEYS or key.startswith(("teacher_approx", "teacher_clip", "explore_")):
        return f"losses/{key}"
    if key in CHART_KEYS or key.startswith("episode_"):
        return f"charts/{key}"
    return f"train/{key}"


def log_row(
    writer: Any, row: dict[str, Any], step: int, skip: Sequence[str] = ("update", "frames")
) -> None:
    """Every finite number of `row` under its `tag`, at `step` (frames)."""
    if writer is None:
        return
    for key, value in row.items():
        if key in skip or not isinstance(value, int | float) or value != value:
            continue
        writer.add_scalar(tag(key), value, step)
    writer.flush()


# ------------------------------------------------------------------------------ progress


class ProgressLine:
    """Progress on stderr with steps/s: a rich bar on a terminal; elsewhere (a log file) one
    line per `update` call. Disabled: silent."""

    def __init__(
        self, label: str, total: int, done: int = 0, unit: str = "frames", enabled: bool = True
    ) -> None:
        self.label, self.total, self.unit, self.enabled = label, total, unit, enabled
        self._start_done, self._t0 = done, time.perf_counter()
        self._bar: Any = None
        if enabled and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(
                TextColumn(label),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[rate]:>6.0f} " + unit + "/s"),
                TimeRemainingColumn(),
                TextColumn("{task.fields[info]}"),
                console=Console(stderr=True),
            )
            self._bar.start()
            self._task = self._bar.add_task("", total=total, completed=done, rate=0.0, info="")

    def rate(self, done: int) -> float:
        return (done - self._start_done) / max(time.perf_counter() - self._t0, 1e-9)

    def update(self, done: int, info: str = "") -> None:
        if not self.enabled:
            return
        rate = self.rate(done)
        if self._bar is not None:
            self._bar.update(self._task, completed=done, rate=rate, info=info)
            return
        left = (self.total - done) / rate if rate > 0 else float("nan")
        eta = time.strftime("%H:%M:%S", time.gmtime(left)) if left == left else "-"
        print(
            f"{self.label} {done}/{self.total} {self.unit} {rate:.0f} {self.unit}/s eta {eta}"
            + (f"  {info}" if info else ""),
            file=sys.stderr,
            flush=True,
        )

    def print(self, text: str) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.console.print(text)
        else:
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def __enter__(self) -> ProgressLine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ------------------------------------------------------------------------------ signals


class StopFlag:
    """Set by SIGINT/SIGTERM while `stop_on_signals` is active (or by `set`, e.g. from a
    parent's event): the loop checks it, saves a checkpoint and raises `Interrupted`."""

    def __init__(self, poll: Callable[[], bool] | None = None) -> None:
        self.signum: int | None = None
        self._poll = poll

    def set(self, signum: int = signal.SIGTERM) -> None:
        if self.signum is None:
            self.signum = signum

    def __bool__(self) -> bool:
        if self.signum is None and self._poll is not None and self._poll():
            self.signum = signal.SIGTERM
        return self.signum is not None

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum else "stop"


class Interrupted(Exception):
    """A run stopped by a signal after saving; `str()` is the one-line message."""

    def __init__(
        self,
        signum: int | None,
        checkpoint: Path | str | None,
        done: str,
        hint: str = "continue with --resume",
    ) -> None:
        self.signum, self.checkpoint, self.done, self.hint = signum, checkpoint, done, hint
        name = signal.Signals(signum).name if signum else "a stop request"
        saved = f"; checkpoint {checkpoint}" if checkpoint is not None else ""
        super().__init__(f"stopped by {name} at {done}{saved} ({hint})")

    def __reduce__(self) -> tuple[Any, ...]:  # across processes (xgx minigrid --jobs)
        return (Interrupted, (self.signum, self.checkpoint, self.done, self.hint))

    @property
    def exit_code(self) -> int:
        return 128 + (self.signum or signal.SIGTERM)


@contextlib.contextmanager
def stop_on_signals(flag: StopFlag | None = None) -> Iterator[StopFlag]:
    """SIGINT and SIGTERM set the flag instead of killing the process; a second one acts at
    once (SIGINT: KeyboardInterrupt, SIGTERM: termination). Handlers are restored on exit. Off the main thread (signals
    cannot be caught there) the flag is only set by `set`."""
    flag = flag if flag is not None else StopFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum: int, frame: object) -> None:
        if flag.signum is None:
            flag.set(signum)
            return
        # asked twice: the loop did not get to its check; the default action, now
        for sig, previous in old.items():
            signal.signal(sig, previous)
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)

    old: dict[int, Any] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        old[sig] = signal.signal(sig, handler)
    try:
        yield flag
    finally:
        for signum, previous in old.items():
            signal.signal(signum, previous)


# ------------------------------------------------------------------------------ child processes

PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int | None = None) -> None:
    """Call first thing in a child process: it is killed (SIGKILL) when its parent dies, also
    when the parent is killed with SIGKILL. Linux: prctl(PR_SET_PDEATHSIG); elsewhere (or if
    prctl fails) a daemon thread polls os.getppid() every second. `parent_pid`: the parent as
    the parent saw itself; if it is already gone the child exits at once."""
    parent = os.getppid() if parent_pid is None else parent_pid
    if parent == os.getpid():
        raise ValueError("die_with_parent: called in the parent itself")
    armed = False
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)
    if armed:
        return

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(1.0)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def child_init(parent_pid: int, ignore_sigint: bool = True) -> None:
    """Initializer of worker processes: die with the parent; leave Ctrl-C (sent to the whole
    process group by a terminal) to the parent, which stops its workers itself."""
    die_with_parent(parent_pid)
    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
