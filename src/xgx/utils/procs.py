"""Processes: stopping on SIGINT/SIGTERM with a checkpoint, and children that die with their
parent.

SIGINT and SIGTERM (`stop_on_signals`) only set a flag; the trainer's loop saves a checkpoint and
raises `Interrupted`, which the command prints as one line (exit 128 + the signal's number). A
second signal acts at once. Child processes call `die_with_parent` (or `child_init`, a pool's
initializer) so that they end with their parent even when it is killed with SIGKILL.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any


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
