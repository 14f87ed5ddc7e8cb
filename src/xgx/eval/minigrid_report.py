"""Summaries and plots of MiniGrid runs: return vs frames, mean and min-max band over seeds.

Inputs are the result dicts of `xgx.train.minigrid.train_run` (each with its `curve`, a list of
per-update rows, and its two evaluations).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

COLORS = {"ppo": "tab:blue", "xgx": "tab:red"}


def frames_to_reach(curve: list[dict[str, float]], threshold: float) -> int | None:
    """First frame count at which the training-return curve reaches `threshold`, or None.

    Only rows whose return window is full count: early on, the only finished episodes are the
    short (hence high-return) ones, which would report a threshold crossing too early.
    """
    for row in curve:
        if row.get("window_full", 1) and row["train_return"] >= threshold:
            return int(row["frames"])
    return None


def value_at(curve: list[dict[str, float]], frames: int) -> float:
    """Training return of the last update at or before `frames` (0 before the first update)."""
    rows = [r for r in curve if r["frames"] <= frames]
    return float(rows[-1]["train_return"]) if rows else 0.0


def _nanmean(values: list[float]) -> float:
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def _ms(values: list[float]) -> dict[str, float]:
    """Mean and std over seeds, ignoring NaN (e.g. teacher stats of PPO, which has none)."""
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    return (
        {"mean": float(a.mean()), "std": float(a.std())}
        if a.size
        else {"mean": float("nan"), "std": float("nan")}
    )


def summarise(
    results: list[dict[str, Any]], threshold: float = 0.9, at_frames: int | None = None
) -> dict[str, Any]:
    """Per algorithm: final training return, both evaluation returns (mean ± std over seeds),
    frames until the training return first reaches `threshold`, the return at `at_frames`
    (default: the runs' budget; the key names the frames, `train_return_at_{at_frames}`, and
    `at_frames` is recorded), and the PPO diagnostics averaged over training (approx_kl,
    clipfrac, on teacher steps too)."""
    if at_frames is None:
        at_frames = budget_of(results)
    algos: dict[str, Any] = {}
    for algo in sorted({r["algo"] for r in results}):
        runs = sorted((r for r in results if r["algo"] == algo), key=lambda r: r["seed"])
        entry: dict[str, Any] = {
            "seeds": [r["seed"] for r in runs],
            "frames": [r["frames"] for r in runs],
            "train_return_final": _ms([r["curve"][-1]["train_return"] for r in runs]),
            f"train_return_at_{at_frames}": _ms([value_at(r["curve"], at_frames) for r in runs]),
            f"frames_to_{threshold}": [frames_to_reach(r["curve"], threshold) for r in runs],
            "train_steps_per_s": _ms([r["train_steps_per_s"] for r in runs]),
        }
        for key in (
            "approx_kl",
            "clipfrac",
            "explore_approx_kl",
            "explore_clipfrac",
            "teacher_approx_kl",
            "teacher_clipfrac",
            "entropy",
            "teacher_fraction",
        ):
            entry[key] = _ms([_nanmean([row.get(key, np.nan) for row in r["curve"]]) for r in runs])
        entry["entropy_final"] = _ms([r["curve"][-1]["entropy"] for r in runs])
        for mode in ("policy+exploit", "policy"):
            if all("eval" in r for r in runs):
                entry[f"eval_{mode}"] = _ms([r["eval"][mode]["return_mean"] for r in runs])
                entry[f"eval_{mode}_success"] = _ms([r["eval"][mode]["success"] for r in runs])
        entry["per_seed"] = [
            {
                "seed": r["seed"],
                "final_train_return": r["curve"][-1]["train_return"],
                **r.get("eval", {}),
            }
            for r in runs
        ]
        algos[algo] = entry
    return {
        "env": results[0]["env"] if results else "",
        "threshold": threshold,
        "at_frames": at_frames,
        "algos": algos,
    }


def budget_of(results: list[dict[str, Any]]) -> int:
    """The runs' frame budget: `budget_frames` of their results (frames reached, for results
    written before it was recorded)."""
    return max((int(r.get("budget_frames", r["frames"])) for r in results), default=0)


def plot_returns(results: list[dict[str, Any]], path: Path, title: str = "") -> Path:
    """Training return vs frames: one line per algorithm (mean over seeds) and its min-max band;
    faded and dashed until the return window is full in every seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for algo in sorted({r["algo"] for r in results}):
        runs = [r for r in results if r["algo"] == algo]
        length = min(len(r["curve"]) for r in runs)
        frames = np.array([row["frames"] for row in runs[0]["curve"][:length]])
        ys = np.array([[row["train_return"] for row in r["curve"][:length]] for r in runs])
        full = np.asarray(
            np.array(
                [[row.get("window_full", 1) for row in r["curve"][:length]] for r in runs],
                dtype=bool,
            ).all(axis=0)
        )
        color = COLORS.get(algo)
        mean, low, high = ys.mean(0), ys.min(0), ys.max(0)
        # before every seed has 100 finished episodes the window over-represents short (successful)
        # episodes: drawn faded, and not used for "frames to 0.9"
        early = np.array(~full)
        early[1:] |= ~full[:-1]  # include the first full point so the two parts join
        ax.plot(np.where(early, frames, np.nan), mean, color=color, alpha=0.35, linestyle="--")
        ax.plot(
            np.where(full, frames, np.nan),
            mean,
            color=color,
            label=f"{algo.upper()} ({len(runs)} seeds)",
        )
        ax.fill_between(frames, low, high, where=full, color=color, alpha=0.2)
    ax.set_xlabel("frames (environment steps)")
    ax.set_ylabel("training return (last 100 episodes)")
    ax.set_ylim(-0.02, 1.0)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
