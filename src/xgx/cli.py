"""The `xgx` command: a thin dispatcher over subcommand modules.

Each subcommand lives in the module that owns it and exposes `main(argv: list[str]) -> int`,
which parses its own typed dataclass config with `tyro`. The table below maps a command path
(e.g. `xgx bench trainer`) to that function; the longest matching prefix wins, so independent
layers register their commands here without touching each other's code.

Bad input (a `ValueError`, e.g. a malformed dataset or agent option, a `FileNotFoundError`, or a
`CheckpointError`) is reported here, once for every command: one line `xgx COMMAND: message` on
stderr and exit status 2. Any other exception is a bug and keeps its traceback; `--debug`
anywhere on the command line, or `XGX_DEBUG=1`, shows the traceback of bad input too. A fatal
signal (a segfault in native code) prints the Python stack of every thread (`faulthandler`).
"""

from __future__ import annotations

import contextlib
import faulthandler
import importlib
import os
import sys
from collections.abc import Callable, Sequence

from xgx.utils.memory import keep_large_allocations
from xgx.utils.options import TRUE_WORDS

# command path -> (module, function, one-line help)
COMMANDS: dict[tuple[str, ...], tuple[str, str, str]] = {
    ("minigrid",): ("xgx.train.minigrid", "main", "train PPO / XGX on MiniGrid, evaluate, plot"),
    ("bench", "trainer"): ("xgx.bench.trainer", "main", "PPO trainer throughput on MiniGrid"),
    ("dataset", "make"): (
        "xgx.envs.objectnav.dataset_cli",
        "make_main",
        "write ObjectNav episodes",
    ),
    ("dataset", "validate"): ("xgx.envs.objectnav.dataset_cli", "validate_main", "check episodes"),
    ("objectnav", "view"): ("xgx.eval.viewer.episode", "main", "PNG / MP4 of an ObjectNav episode"),
    ("objectnav", "replay"): (
        "xgx.eval.viewer.replay",
        "main",
        "PNG / MP4 of an evaluated episode",
    ),
    ("eval",): ("xgx.eval.objectnav", "main", "evaluate an agent on ObjectNav (JSONL + summary)"),
    ("benchmark", "objectnav"): ("xgx.bench.benchmark", "main", "the paper's tables on ObjectNav"),
    ("bench", "env"): ("xgx.bench.env", "main", "ObjectNav env and renderer throughput"),
    ("segmenter", "train"): ("xgx.train.segmenter", "main", "train the RGB-D segmenter"),
    ("segmenter", "eval"): ("xgx.eval.segmenter", "main", "segmenter IoU + last-mile effect"),
    ("segmenter", "calibrate"): (
        "xgx.train.segmenter_calibration",
        "main",
        "fit the segmenter's temperature + class biases on held-out frames",
    ),
    ("train",): ("xgx.train.rl", "main", "RL fine-tuning on ObjectNav: PPO or XGX, torchrun-ready"),
    ("bench", "train"): ("xgx.bench.train", "main", "xgx train steps/s with 1, 2, ... processes"),
    ("il",): ("xgx.train.il", "main", "behaviour cloning of the explorer from demonstrations"),
    ("demos",): ("xgx.train.demos", "main", "record expert demonstrations (chunked, resumable)"),
    ("bench", "exploit"): (
        "xgx.bench.exploit",
        "main",
        "exploit module time per step (closed loop)",
    ),
    ("serve",): ("xgx.runtime.server", "main", "the agent for a robot over ZeroMQ + msgpack"),
}


def _usage() -> str:
    width = max(len(" ".join(k)) for k in COMMANDS)
    lines = ["usage: xgx COMMAND [ARGS] (xgx COMMAND --help for its options)", "", "commands:"]
    for path, (_, _, text) in sorted(COMMANDS.items()):
        lines.append(f"  {' '.join(path):<{width}}  {text}")
    return "\n".join(lines)


def resolve(argv: Sequence[str]) -> tuple[Callable[[list[str]], int], list[str]] | None:
    """Find the command for `argv`: longest registered prefix; returns (function, rest)."""
    for n in range(min(len(argv), max(len(k) for k in COMMANDS)), 0, -1):
        key = tuple(argv[:n])
        if key in COMMANDS:
            module, func, _ = COMMANDS[key]
            return getattr(importlib.import_module(module), func), list(argv[n:])
    return None


DEBUG_FLAG = "--debug"
DEBUG_ENV = "XGX_DEBUG"


def input_errors() -> tuple[type[Exception], ...]:
    """The exception types that mean bad input rather than a bug (see the module docstring)."""
    found: list[type[Exception]] = [ValueError, FileNotFoundError]
    # imported (with torch) only by commands that read checkpoints: none raised if not imported
    checkpoint = sys.modules.get("xgx.utils.checkpoint")
    if checkpoint is not None:
        found.append(checkpoint.CheckpointError)
    return tuple(found)


def one_line(exc: BaseException) -> str:
    """The exception's message on one line (its lines joined by '; ')."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return "; ".join(lines) or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    if not faulthandler.is_enabled():  # a segfault in native code prints the Python stack
        with contextlib.suppress(AttributeError, OSError, ValueError):  # stderr without a file
            faulthandler.enable(all_threads=True)
    keep_large_allocations()  # large blocks stay in the heap (`xgx.utils.memory`)
    args = list(sys.argv[1:] if argv is None else argv)
    debug = DEBUG_FLAG in args or os.environ.get(DEBUG_ENV, "").strip().lower() in TRUE_WORDS
    args = [a for a in args if a != DEBUG_FLAG]
    if not args or args[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    found = resolve(args)
    if found is None:
        print(f"xgx: unknown command {' '.join(args[:2])!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    func, rest = found
    command = " ".join(args[: len(args) - len(rest)])
    try:
        return int(func(rest) or 0)
    except Exception as exc:
        if debug or not isinstance(exc, input_errors()):
            raise
        print(f"xgx {command}: {one_line(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
