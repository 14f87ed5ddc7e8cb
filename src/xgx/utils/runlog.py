"""What every trainer shows and logs beside its checkpoints: TensorBoard tags in four families,
and a progress line with steps/s.

Tags (`tag`), by what a value measures: `charts/` what the agent achieves in its training
episodes (returns, success, teacher fraction), `losses/` the optimisation's statistics (the PPO
and BC losses, KL, clip fraction, gradient norm), `eval/` held-out measurements (keys `eval_*`,
`val_*`), `train/` throughput and schedule (steps/s, seconds, learning rates). A tag is the
family and the curve.csv column, so a chart is found in the curve by its name.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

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
