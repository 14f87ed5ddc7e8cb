"""`xgx il`: behaviour cloning of the ObjectNav explorer from expert demonstrations.

Loads a demonstration folder (`xgx demos`), resized to the policy's input resolution, holds out
a fraction of the episodes for validation, and trains the recurrent policy with inflection-
weighted cross-entropy over truncated-BPTT chunks (`xgx.algo.imitation`). Every `val_every`
updates it measures loss and action accuracy on the held-out episodes; every `eval_every`
updates (and at the end) it can run the policy closed-loop on validation ObjectNav episodes
(success, SPL), with and without the exploit module. Checkpoints (`ckpt/ckpt_{update}.pt`,
`latest.pt`) carry the model, optimiser, position in the epoch, GRU state and RNG states, so
`--resume` continues the same curve; `curve.csv`, `curve.png` and TensorBoard events are written
to the run folder. Frames/s counts demonstration steps trained on per second of wall time.
"""

from __future__ import annotations

import json
import math
import random
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import tyro

from xgx import __version__
from xgx.algo.imitation import (
    StreamLayout,
    bc_loss,
    inflection_coef,
    inflection_weights,
    stream_layout,
)
from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.objectnav_net import PRESETS, PolicyConfig, build_objectnav_policy
from xgx.train.demos import Demos, load_demos
from xgx.utils.checkpoint import CheckpointError, read_checkpoint, write_checkpoint
from xgx.utils.runlog import tensorboard_writer, write_curve

CHECKPOINT_KIND = "xgx-il"


@dataclass
class ILConfig:
    """Behaviour cloning of the explorer (inflection weighting, truncated BPTT)."""

    demos: str = "runs/demos/frontier_train"
    """demonstration folder written by `xgx demos`"""
    preset: str = "cpu"
    """policy preset: cpu or paper"""
    run_dir: str = "runs/il/cpu"
    """output folder (checkpoints, curve, TensorBoard)"""
    epochs: float = 10.0
    """passes over the training episodes"""
    num_streams: int = 16
    """episodes trained in parallel (the batch's N)"""
    chunk_len: int = 32
    """truncated-BPTT length (the batch's T)"""
    lr: float = 5e-4
    """Adam learning rate (cosine decay to 10% over the run)"""
    weight_decay: float = 0.0
    max_grad_norm: float = 1.0
    inflection_coef: float | None = None
    """weight of inflection steps (default: total steps / inflections, Habitat-Web)"""
    val_fraction: float = 0.05
    """held-out fraction of the episodes"""
    max_episodes: int | None = None
    """use at most this many (successful) demonstrations"""
    success_only: bool = True
    """train on the expert's successful episodes only"""
    val_every: int = 200
    """updates between held-out loss/accuracy measurements"""
    ckpt_every: int = 500
    """updates between checkpoints"""
    eval_every: int = 0
    """updates between closed-loop evaluations (0: only at the end if eval_episodes > 0)"""
    eval_episodes: int = 0
    """validation ObjectNav episodes per closed-loop evaluation"""
    eval_camera: str = "128"
    """camera of the closed-loop evaluation (the demonstrations' camera)"""
    seed: int = 0
    threads: int = 2
    """torch CPU threads"""
    resume: bool = False
    """continue from run_dir/latest.pt"""
    progress: bool = True
    image_hw: tuple[int, int] | None = None
    """override the preset's input resolution (a divisor of the camera's)"""
    hidden_size: int | None = None
    """override the preset's GRU width"""


def policy_config(cfg: ILConfig) -> PolicyConfig:
    pcfg = PRESETS[cfg.preset]()
    if cfg.image_hw is not None:
        pcfg.image_hw = tuple(cfg.image_hw)  # type: ignore[assignment]
    if cfg.hidden_size is not None:
        pcfg.hidden_size = cfg.hidden_size
    return pcfg


# ------------------------------------------------------------------------------ batches


def batch(
    demos: Demos, layout: StreamLayout, weights: np.ndarray, prev: np.ndarray, chunk: int, t: int
) -> dict[str, torch.Tensor]:
    """Tensors of chunk `chunk` (T = t steps) of the layout: obs (T, N, ...), actions, ..."""
    rows = slice(chunk * t, (chunk + 1) * t)
    idx = layout.step[rows]
    valid = layout.valid[rows]
    return {
        "rgb": torch.from_numpy(demos.rgb[idx]),
        "depth": torch.from_numpy(demos.depth[idx].astype(np.float32)),
        "gps": torch.from_numpy(demos.gps[idx]),
        "compass": torch.from_numpy(demos.compass[idx]),
        "objectgoal": torch.from_numpy(demos.objectgoal[idx]),
        "actions": torch.from_numpy(demos.action[idx]),
        "prev_actions": torch.from_numpy(prev[idx]),
        "episode_start": torch.from_numpy(layout.episode_start[rows]),
        "weights": torch.from_numpy(np.where(valid, weights[idx], 0.0).astype(np.float32)),
    }


OBS = ("rgb", "depth", "gps", "compass", "objectgoal")


def previous_actions(demos: Demos) -> np.ndarray:
    """(S,) the expert's previous action (0 at episode starts; the policy masks it there)."""
    prev = np.zeros_like(demos.action)
    prev[1:] = demos.action[:-1]
    prev[demos.episode_start] = 0
    return prev


def episode_start_flags(demos: Demos) -> np.ndarray:
    flags = np.zeros(demos.num_steps, dtype=bool)
    flags[demos.episode_start] = True
    return flags


@torch.no_grad()
def held_out_stats(
    policy: RecurrentActorCritic, demos: Demos, weights: np.ndarray, cfg: ILConfig
) -> dict[str, float]:
    """Weighted loss and accuracy on held-out episodes (whole episodes, GRU carried)."""
    policy.eval()
    layout = stream_layout(
        demos.episode_start, demos.episode_len, cfg.num_streams, cfg.chunk_len, None
    )
    prev = previous_actions(demos)
    hidden = policy.initial_hidden(cfg.num_streams)
    loss_sum = weight_sum = right = real = right_inflection = inflection = 0.0
    for c in range(layout.num_chunks // cfg.chunk_len):
        b = batch(demos, layout, weights, prev, c, cfg.chunk_len)
        logits, _, hidden = policy.forward_sequence(
            {k: b[k] for k in OBS}, hidden, b["episode_start"], b["prev_actions"]
        )
        _, stats = bc_loss(logits, b["actions"], b["weights"])
        n, m = float((b["weights"] > 0).sum()), float((b["weights"] > 1).sum())
        w = float(b["weights"].sum())
        loss_sum += stats["loss"] * w
        weight_sum += w
        right += stats["accuracy"] * n
        real += n
        right_inflection += stats["inflection_accuracy"] * m
        inflection += m
    policy.train()
    return {
        "val_loss": loss_sum / max(weight_sum, 1e-8),
        "val_accuracy": right / max(real, 1.0),
        "val_inflection_accuracy": right_inflection / max(inflection, 1.0),
    }


def closed_loop(
    policy: RecurrentActorCritic, cfg: ILConfig, exploit: bool, episodes: int
) -> dict[str, float]:
    """Success and SPL of the policy on the first `episodes` validation episodes."""
    from xgx.agents.policy_agent import policy_agent
    from xgx.envs.objectnav.env import ObjectNavEnv
    from xgx.eval.objectnav import evaluate, summarize

    env = ObjectNavEnv(split="val", camera=cfg.eval_camera, compute_coverage=False)
    env.reset(seed=cfg.seed)
    agent = policy_agent(env, policy=policy, exploit=exploit, seed=cfg.seed)
    policy.eval()
    records = evaluate(env, agent, list(range(min(episodes, len(env.episodes)))))
    policy.train()
    env.close()
    s = summarize(records)
    tag = "exploit_" if exploit else ""
    return {f"eval_{tag}success": s["success"], f"eval_{tag}spl": s["spl"]}


# ------------------------------------------------------------------------------ the loop


@dataclass
class State:
    update: int = 0
    epoch: int = 0
    chunk: int = 0
    frames: int = 0
    train_seconds: float = 0.0


def lr_at(update: int, total: int, cfg: ILConfig) -> float:
    """Cosine decay from `lr` to `lr / 10`."""
    progress = min(update / max(total, 1), 1.0)
    return cfg.lr * (0.1 + 0.9 * 0.5 * (1.0 + math.cos(math.pi * progress)))


def split_episodes(n: int, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, val) episode positions: a fixed random hold-out."""
    order = np.random.default_rng([seed, 7]).permutation(n)
    k = max(1, int(round(n * fraction))) if fraction > 0 and n > 1 else 0
    return np.sort(order[k:]), np.sort(order[:k])


def train(cfg: ILConfig) -> dict[str, Any]:
    torch.set_num_threads(cfg.threads)
    run_dir = Path(cfg.run_dir)
    pcfg = policy_config(cfg)
    torch.manual_seed(cfg.seed)  # before building: the initial weights come from the seed
    random.seed(cfg.seed)
    policy = build_objectnav_policy(pcfg)
    optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    state = State()
    curve: list[dict[str, float]] = []
    hidden = policy.initial_hidden(cfg.num_streams)
    if cfg.resume:
        ckpt = read_checkpoint(
            run_dir / "latest.pt", {"kind", "model", "optimizer", "state", "il_config"}
        )
        if ckpt["kind"] != CHECKPOINT_KIND:
            raise CheckpointError(f"{run_dir / 'latest.pt'} is a {ckpt['kind']!r} checkpoint")
        if ckpt["policy_config"] != asdict(pcfg):
            raise CheckpointError(f"{run_dir / 'latest.pt'} was trained with another policy config")
        policy.load_state_dict(ckpt["model"])
        optimizer.load_state_dict(ckpt["optimizer"])
        state = State(**ckpt["state"])
        curve = ckpt["curve"]
        hidden = ckpt["hidden"]
        torch.set_rng_state(ckpt["rng"]["torch"])
        random.setstate(ckpt["rng"]["python"])
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps(asdict(cfg), indent=2) + "\n")

    t_load = time.perf_counter()
    all_demos = load_demos(cfg.demos, pcfg.image_hw, cfg.success_only, cfg.max_episodes)
    train_idx, val_idx = split_episodes(all_demos.num_episodes, cfg.val_fraction, cfg.seed)
    demos, val = all_demos.subset(train_idx), all_demos.subset(val_idx)
    del all_demos
    load_seconds = time.perf_counter() - t_load
    coef = cfg.inflection_coef or inflection_coef(demos.action, episode_start_flags(demos))
    weights = inflection_weights(demos.action, episode_start_flags(demos), coef)
    val_weights = inflection_weights(val.action, episode_start_flags(val), coef)
    prev = previous_actions(demos)
    info = {
        "train_episodes": demos.num_episodes,
        "train_steps": demos.num_steps,
        "val_episodes": val.num_episodes,
        "inflection_coef": coef,
        "load_seconds": load_seconds,
    }
    _say(cfg, f"il: {json.dumps(info)}")

    def layout_of(epoch: int) -> StreamLayout:
        rng = np.random.default_rng([cfg.seed, epoch])
        return stream_layout(
            demos.episode_start, demos.episode_len, cfg.num_streams, cfg.chunk_len, rng
        )

    layout = layout_of(state.epoch)
    chunks_per_epoch = layout.num_chunks // cfg.chunk_len
    total_updates = int(math.ceil(cfg.epochs * chunks_per_epoch))
    writer = tensorboard_writer(run_dir)
    window: list[dict[str, float]] = []
    t0 = time.perf_counter()
    seconds_before = state.train_seconds
    policy.train()
    while state.update < total_updates:
        if state.chunk >= layout.num_chunks // cfg.chunk_len:
            state.epoch += 1
            state.chunk = 0
            layout = layout_of(state.epoch)
            hidden = policy.initial_hidden(cfg.num_streams)
        b = batch(demos, layout, weights, prev, state.chunk, cfg.chunk_len)
        for group in optimizer.param_groups:
            group["lr"] = lr_at(state.update, total_updates, cfg)
        logits, _, hidden = policy.forward_sequence(
            {k: b[k] for k in OBS}, hidden, b["episode_start"], b["prev_actions"]
        )
        hidden = hidden.detach()
        loss, stats = bc_loss(logits, b["actions"], b["weights"])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.max_grad_norm)
        optimizer.step()
        state.update += 1
        state.chunk += 1
        state.frames += int((b["weights"] > 0).sum())
        stats["grad_norm"] = float(grad_norm)
        window.append(stats)
        state.train_seconds = seconds_before + time.perf_counter() - t0
        if state.update % cfg.val_every == 0 or state.update == total_updates:
            row = _row(state, window, optimizer, chunks_per_epoch)
            if val.num_episodes:
                row.update(held_out_stats(policy, val, val_weights, cfg))
            window = []
            if cfg.eval_episodes and (
                (cfg.eval_every and state.update % cfg.eval_every == 0)
                or state.update == total_updates
            ):
                for exploit in (False, True):
                    row.update(closed_loop(policy, cfg, exploit, cfg.eval_episodes))
            curve.append(row)
            _log(writer, row)
            _say(cfg, _line(row, total_updates))
            write_curve(run_dir / "curve.csv", curve)
        if state.update % cfg.ckpt_every == 0 or state.update == total_updates:
            _save(run_dir, policy, optimizer, cfg, pcfg, state, curve, hidden, info)
    writer.close()
    plot_curve(curve, run_dir / "curve.png", cfg)
    summary = {
        "run_dir": str(run_dir),
        "updates": state.update,
        "epochs": cfg.epochs,
        "frames": state.frames,
        "train_seconds": state.train_seconds,
        "frames_per_s": state.frames / max(state.train_seconds, 1e-9),
        "final": curve[-1] if curve else {},
        **info,
        "policy_config": asdict(pcfg),
        "parameters": sum(p.numel() for p in policy.parameters()),
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _row(
    state: State, window: list[dict[str, float]], optimizer: Any, chunks_per_epoch: int
) -> dict[str, float]:
    row: dict[str, float] = {
        "update": state.update,
        "epoch": state.epoch + state.chunk / max(chunks_per_epoch, 1),
        "frames": state.frames,
        "seconds": state.train_seconds,
        "frames_per_s": state.frames / max(state.train_seconds, 1e-9),
        "lr": optimizer.param_groups[0]["lr"],
    }
    for key in ("loss", "accuracy", "inflection_accuracy", "grad_norm"):
        row[key] = float(np.mean([w[key] for w in window])) if window else float("nan")
    return row


def _save(
    run_dir: Path,
    policy: RecurrentActorCritic,
    optimizer: torch.optim.Optimizer,
    cfg: ILConfig,
    pcfg: PolicyConfig,
    state: State,
    curve: list[dict[str, float]],
    hidden: torch.Tensor,
    info: dict[str, Any],
) -> None:
    write_checkpoint(
        run_dir,
        {
            "kind": CHECKPOINT_KIND,
            "version": __version__,
            "il_config": asdict(cfg),
            "policy_config": asdict(pcfg),
            "model": policy.state_dict(),
            "optimizer": optimizer.state_dict(),
            "state": asdict(state),
            "curve": curve,
            "hidden": hidden,
            "info": info,
            "rng": {"torch": torch.get_rng_state(), "python": random.getstate()},
        },
        state.update,
    )


def _log(writer: Any, row: dict[str, float]) -> None:
    step = int(row["frames"])
    for key, value in row.items():
        if key in ("update", "frames", "epoch"):
            continue
        group = "eval" if key.startswith("eval_") else "val" if key.startswith("val_") else "train"
        writer.add_scalar(f"{group}/{key}", value, step)
    writer.flush()


def _line(row: dict[str, float], total: int) -> str:
    parts = [f"update {int(row['update'])}/{total}", f"frames {int(row['frames'])}"]
    for key in ("loss", "accuracy", "val_loss", "val_accuracy", "val_inflection_accuracy"):
        if key in row:
            parts.append(f"{key} {row[key]:.3f}")
    for key in ("eval_success", "eval_spl", "eval_exploit_success", "eval_exploit_spl"):
        if key in row:
            parts.append(f"{key} {row[key]:.3f}")
    parts.append(f"{row['frames_per_s']:.0f} frames/s")
    return "  ".join(parts)


def _say(cfg: ILConfig, text: str) -> None:
    if cfg.progress:
        print(text, file=sys.stderr, flush=True)


def plot_curve(curve: list[dict[str, float]], path: Path, cfg: ILConfig) -> None:
    """Loss and accuracy (train and held-out) and closed-loop success vs demonstration frames."""
    if not curve:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = [r["frames"] / 1e6 for r in curve]
    evals = [r for r in curve if "eval_success" in r]
    fig, axes = plt.subplots(1, 3 if evals else 2, figsize=(14 if evals else 10, 4))
    for key, style in (("loss", "-"), ("val_loss", "--")):
        axes[0].plot(frames, [r.get(key, np.nan) for r in curve], style, label=key)
    axes[0].set_ylabel("inflection-weighted cross-entropy")
    for key, style in (
        ("accuracy", "-"),
        ("val_accuracy", "--"),
        ("val_inflection_accuracy", ":"),
    ):
        axes[1].plot(frames, [r.get(key, np.nan) for r in curve], style, label=key)
    axes[1].set_ylabel("action accuracy")
    if evals:
        for key, marker in (
            ("eval_success", "o-"),
            ("eval_spl", "s--"),
            ("eval_exploit_success", "o-"),
            ("eval_exploit_spl", "s--"),
        ):
            axes[2].plot(
                [r["frames"] / 1e6 for r in evals], [r[key] for r in evals], marker, label=key
            )
        axes[2].set_ylabel(f"val ObjectNav ({cfg.eval_episodes} episodes)")
        axes[2].set_ylim(0, 1)
    for ax in axes:
        ax.set_xlabel("demonstration frames trained on (millions)")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"behaviour cloning, {cfg.preset} preset, demos {Path(cfg.demos).name}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str]) -> int:
    cfg = tyro.cli(ILConfig, args=argv)
    try:
        summary = train(cfg)
    except CheckpointError as exc:
        print(f"xgx il: {exc}", file=sys.stderr)
        return 1
    sys.stdout.write(json.dumps(summary) + "\n")
    return 0
