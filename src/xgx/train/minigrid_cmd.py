"""`xgx minigrid`: train every (algo, seed) pair on a MiniGrid task, evaluate, plot, summarise.

Each run is `xgx.train.minigrid.train_run` in OUT_DIR/{env}__{algo}__{seed}/. Before anything
trains, this process claims every run folder (`xgx.utils.runs.RunDir`: an existing one is
refused without `--resume` or `--overwrite`, a locked one always) and holds their locks while
the runs train here or, with `--jobs N`, in N worker processes. Workers die with this process
(also on SIGKILL) and leave Ctrl-C to it: on SIGINT/SIGTERM it asks every running run to save a
checkpoint and stop, then exits with one line. Outputs in OUT_DIR: `summary_{env}.json` (its
`train_return_at_{frames}` is the return at this command's budget) and `return_{env}.png`.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_lib
import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import tyro

from xgx.envs.minigrid import resolve_env_id
from xgx.train.minigrid import Algo, RunConfig, run_name, train_run, validate
from xgx.utils.checkpoint import CheckpointError
from xgx.utils.config import RESUME_LATEST, ResumeArg, require_positive
from xgx.utils.device import Device, resolve_device
from xgx.utils.procs import Interrupted, StopFlag, child_init, stop_on_signals
from xgx.utils.runs import RunDir, write_json


@dataclass
class MiniGridCommand:
    """Train and compare PPO and XGX on a MiniGrid task, then plot and summarise."""

    env: str = "empty"
    """`empty` (Empty-16x16), `fourrooms`, `lava` (LavaCrossingS9N1) or any MiniGrid id."""
    algo: tuple[Algo, ...] = ("ppo", "xgx")
    """Algorithms to train."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """One run per seed and algorithm."""
    frames: int = 500_000
    """Training budget per run, in environment steps (reached exactly, also on resume)."""
    out_dir: Path = Path("runs/minigrid")
    """Experiment folder; runs go to OUT_DIR/{env}__{algo}__{seed}/."""
    resume: ResumeArg = None
    """Continue each run from its latest.pt (or, for a single run, from the checkpoint given)."""
    overwrite: bool = False
    """Empty existing run folders instead of refusing to start."""
    jobs: int = 1
    """Runs trained in parallel processes."""
    device: Device = "cpu"
    """Policy and learner of every run: cpu, cuda or auto (cuda if torch sees a GPU)."""
    run: RunConfig = field(default_factory=RunConfig)
    """Options shared by every run (env, algo, seed and frames above take precedence)."""


def main(argv: list[str]) -> int:
    cmd = tyro.cli(MiniGridCommand, args=argv)
    require_positive(cmd, ("frames", "jobs"))
    resolve_env_id(cmd.env)
    resolve_device(cmd.device)  # refused here, in one line, before any folder is claimed
    runs = [
        validate(
            replace(
                cmd.run, env=cmd.env, algo=algo, seed=seed, frames=cmd.frames, device=cmd.device
            )
        )
        for algo in cmd.algo
        for seed in cmd.seeds
    ]
    if not runs:
        raise ValueError("no runs: give at least one --algo and one --seeds")
    if cmd.resume not in (None, RESUME_LATEST) and len(runs) > 1:
        raise ValueError("--resume CKPT continues one run: give one --algo and one --seeds")
    folders: list[RunDir] = []
    try:
        for cfg in runs:  # claim every folder before anything trains
            folders.append(RunDir.open(cmd.out_dir / run_name(cfg), cmd.resume, cmd.overwrite))
        with stop_on_signals() as stop:
            results = _train_all(runs, cmd, stop)
    except (CheckpointError, Interrupted) as exc:
        print(f"xgx minigrid: {exc}", file=sys.stderr)
        return exc.exit_code if isinstance(exc, Interrupted) else 1
    finally:
        for folder in folders:
            folder.close()
    from xgx.eval.minigrid_report import plot_returns, summarise

    summary = summarise(results, at_frames=cmd.frames)
    stem = cmd.env.replace("/", "_")
    summary_path = write_json(cmd.out_dir / f"summary_{stem}.json", summary)
    plot_path = plot_returns(
        results, cmd.out_dir / f"return_{stem}.png", title=resolve_env_id(cmd.env)
    )
    _print_table(summary)
    print(f"plot: {plot_path}\nsummary: {summary_path}")
    return 0


# ---------------------------------------------------------------- training the runs

_WORKER: dict[str, Any] = {}


def _init_worker(parent_pid: int, stop_event: Any, progress: Any) -> None:
    child_init(parent_pid)  # die with the parent; Ctrl-C is the parent's to handle
    _WORKER["stop"] = StopFlag(poll=stop_event.is_set)
    _WORKER["progress"] = progress


def _run_worker(cfg: RunConfig, run_dir: Path, resume: str | None) -> dict[str, Any]:
    queue = _WORKER["progress"]
    return train_run(
        cfg,
        run_dir,
        resume,
        progress=lambda n: queue.put((run_name(cfg), n)),
        stop=_WORKER["stop"],
        lock=False,  # the parent holds it
    )


def _train_all(runs: list[RunConfig], cmd: MiniGridCommand, stop: StopFlag) -> list[dict[str, Any]]:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[sps]:>6.0f} steps/s"),
        TimeRemainingColumn(),
    )
    with Progress(*columns) as bar:
        tasks = {run_name(c): bar.add_task(run_name(c), total=c.frames, sps=0.0) for c in runs}
        started = {name: time.perf_counter() for name in tasks}
        done_frames = dict.fromkeys(tasks, 0)

        def advance(name: str, n: int) -> None:
            done_frames[name] += n
            rate = done_frames[name] / max(time.perf_counter() - started[name], 1e-9)
            bar.update(tasks[name], advance=n, sps=rate)

        def advancer(name: str) -> Callable[[int], None]:
            started[name] = time.perf_counter()
            return lambda n: advance(name, n)

        if cmd.jobs <= 1:
            return [
                train_run(
                    c,
                    cmd.out_dir / run_name(c),
                    cmd.resume,
                    advancer(run_name(c)),
                    stop=stop,
                    lock=False,
                )
                for c in runs
            ]
        ctx = mp.get_context("spawn")
        progress, stop_event = ctx.Queue(), ctx.Event()
        init = (os.getpid(), stop_event, progress)
        with ProcessPoolExecutor(
            cmd.jobs, mp_context=ctx, initializer=_init_worker, initargs=init
        ) as pool:
            futures = [
                pool.submit(_run_worker, c, cmd.out_dir / run_name(c), cmd.resume) for c in runs
            ]

            def drain() -> None:
                while True:
                    try:
                        advance(*progress.get_nowait())
                    except queue_lib.Empty:
                        return

            while not all(f.done() for f in futures):
                if stop:
                    stop_event.set()  # every run saves after its update and stops
                    for f in futures:
                        f.cancel()  # those not started yet
                drain()
                time.sleep(0.2)
            drain()
            return _results(futures, stop)


def _results(futures: list[Future[dict[str, Any]]], stop: StopFlag) -> list[dict[str, Any]]:
    """The runs' results; if any was stopped, one `Interrupted` naming all checkpoints."""
    results, stopped = [], []
    for f in futures:
        if f.cancelled():
            continue
        exc = f.exception()
        if isinstance(exc, Interrupted):
            stopped.append(exc)
        elif exc is not None:
            raise exc
        else:
            results.append(f.result())
    if stopped or any(f.cancelled() for f in futures):
        saved = ", ".join(str(e.checkpoint) for e in stopped if e.checkpoint is not None)
        raise Interrupted(stop.signum, saved or None, f"{len(stopped)} run(s) in progress")
    return results


def _print_table(summary: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{summary['env']}: return (mean ± std over seeds)")
    for col in (
        "algo",
        "seeds",
        "train return (end)",
        "eval policy+exploit",
        "eval policy",
        "frames to 0.9",
    ):
        table.add_column(col)
    for algo, s in summary["algos"].items():
        table.add_row(
            algo,
            str(len(s["seeds"])),
            f"{s['train_return_final']['mean']:.3f} ± {s['train_return_final']['std']:.3f}",
            _pm(s.get("eval_policy+exploit")),
            _pm(s.get("eval_policy")),
            str(s["frames_to_0.9"]),
        )
    Console().print(table)


def _pm(stat: dict[str, float] | None) -> str:
    return "-" if stat is None else f"{stat['mean']:.3f} ± {stat['std']:.3f}"
