"""`xgx il`: behaviour cloning of the ObjectNav explorer from expert demonstrations.

Loads a demonstration folder (`xgx demos`), resized to the policy's input resolution, holds out
a fraction of the episodes for validation, and trains the recurrent policy with inflection-
weighted cross-entropy over truncated-BPTT chunks (`xgx.algo.imitation`). Every `val_every`
updates it measures loss and action accuracy on the held-out episodes; every `eval_every`
updates (and at the end) it can run the policy closed-loop on validation ObjectNav episodes
(success, SPL), with and without the exploit module. Checkpoints (`ckpt/ckpt_{update}.pt`,
`latest.pt`) carry the model, optimiser, position in the epoch, GRU state and RNG states, so
`--resume` (or `--resume CKPT`) continues the same curve; the data split, the batch layout and
the architecture (`FIXED_ON_RESUME`) cannot change on resume and are refused by name before
anything is written. The run folder is `xgx.utils.runs`'s (config.yaml, curve.csv, curve.png,
summary.json, TensorBoard; a non-empty one is refused without `--resume`/`--overwrite`);
SIGINT/SIGTERM save a checkpoint and stop. Frames/s counts demonstration steps trained on per
second of wall time.
"""

from __future__ import annotations

import json
import math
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
from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.policy.stop import bc_step_mask, explorer_may_stop, forbidden_actions
from xgx.train.demos import Demos, count_demos, demos_embodiment, load_demo_groups
from xgx.train.il_config import (
    CHECKPOINT_KIND,
    FIXED_ON_RESUME,
    REQUIRED_KEYS,
    ILConfig,
    policy_config,
    validate,
)
from xgx.utils.checkpoint import CheckpointError, checkpoint_state, fixed_on_resume, set_rng_state
from xgx.utils.device import resolve_device
from xgx.utils.procs import Interrupted, StopFlag, stop_on_signals
from xgx.utils.runlog import ProgressLine, log_row
from xgx.utils.runs import RunDir

# ------------------------------------------------------------------------------ batches


def batch(
    demos: Demos,
    layout: StreamLayout,
    weights: np.ndarray,
    prev: np.ndarray,
    chunk: int,
    t: int,
    device: torch.device | str = "cpu",
) -> dict[str, torch.Tensor]:
    """Tensors of chunk `chunk` (T = t steps) of the layout on `device`: obs (T, N, ...),
    actions, ..."""
    rows = slice(chunk * t, (chunk + 1) * t)
    idx = layout.step[rows]
    valid = layout.valid[rows]
    tensors = {
        "rgb": torch.from_numpy(demos.rgb[idx]),
        "depth": torch.from_numpy(demos.depth[idx].astype(np.float32)),
        "gps": torch.from_numpy(demos.gps[idx]),
        "compass": torch.from_numpy(demos.compass[idx]),
        "objectgoal": torch.from_numpy(demos.objectgoal[idx]),
        "actions": torch.from_numpy(demos.action[idx]),
        "prev_actions": torch.from_numpy(prev[idx]),
        "episode_start": torch.from_numpy(layout.episode_start[rows]),
        "weights": torch.from_numpy(np.where(valid, weights[idx], 0.0).astype(np.float32)),
        "valid": torch.from_numpy(valid),
    }
    return {k: v.to(device) for k, v in tensors.items()}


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
        b = batch(demos, layout, weights, prev, c, cfg.chunk_len, policy.device)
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

    embodiment = demos_embodiment(cfg.demos)
    env = ObjectNavEnv(
        split="val", camera=cfg.eval_camera, compute_coverage=False, embodiment=embodiment
    )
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


def check_resumable(ckpt: dict[str, Any], cfg: ILConfig, pcfg: PolicyConfig, path: Path) -> None:
    """`CheckpointError` naming what makes the checkpoint unfit for this run."""
    if ckpt["kind"] != CHECKPOINT_KIND:
        raise CheckpointError(f"{path} is a {ckpt['kind']!r} checkpoint, not {CHECKPOINT_KIND!r}")
    fixed_on_resume(ckpt["il_config"], asdict(cfg), FIXED_ON_RESUME, str(path))
    saved = ckpt.get("policy_config", {})
    fixed_on_resume(saved, asdict(pcfg), list(saved), f"{path} (its policy)")


def train(cfg: ILConfig) -> dict[str, Any]:
    """Train (or resume) the run `cfg` describes; returns its summary. Raises `Interrupted`
    after saving when SIGINT/SIGTERM stop it."""
    validate(cfg)
    device = resolve_device(cfg.device)
    torch.set_num_threads(cfg.threads)
    with RunDir.open(cfg.run_dir, cfg.resume, cfg.overwrite) as run, stop_on_signals() as stop:
        return _train(cfg, run, stop, device)


def _train(cfg: ILConfig, run: RunDir, stop: StopFlag, device: torch.device) -> dict[str, Any]:
    run_dir = run.path
    pcfg = policy_config(cfg)
    torch.manual_seed(cfg.seed)  # before building: the initial weights come from the seed
    policy = build_objectnav_policy(pcfg).to(device)
    policy.forbid_actions(forbidden_actions(cfg.stop_owner))
    optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    state = State()
    curve: list[dict[str, float]] = []
    hidden = policy.initial_hidden(cfg.num_streams)
    path = run.resume_checkpoint()
    if path is not None:  # read and checked before anything in the folder is rewritten
        ckpt = run.load_resume(REQUIRED_KEYS)
        check_resumable(ckpt, cfg, pcfg, path)
        policy.load_state_dict(ckpt["model"])
        optimizer.load_state_dict(ckpt["optimizer"])
        state = State(**ckpt["state"])
        curve = ckpt["curve"]
        hidden = ckpt["hidden"].to(device)
        set_rng_state(ckpt["rng"])
    run.write_config(asdict(cfg))

    t_load = time.perf_counter()
    folders = [cfg.demos, *cfg.extra_demos]
    n = count_demos(folders, cfg.success_only, cfg.max_episodes)
    train_idx, val_idx = split_episodes(n, cfg.val_fraction, cfg.seed)
    demos, val = load_demo_groups(
        folders, [train_idx, val_idx], pcfg.image_hw, cfg.success_only, cfg.max_episodes
    )
    load_seconds = time.perf_counter() - t_load
    coef = cfg.inflection_coef or inflection_coef(demos.action, episode_start_flags(demos))
    weights = inflection_weights(demos.action, episode_start_flags(demos), coef)
    val_weights = inflection_weights(val.action, episode_start_flags(val), coef)
    # the STOP ownership's targets (`xgx.policy.stop`): the other steps keep weight 0
    target = bc_step_mask(cfg.stop_owner, demos.action, demos.teacher, cfg.exploit_steps)
    weights = np.where(target, weights, 0.0).astype(np.float32)
    val_target = bc_step_mask(cfg.stop_owner, val.action, val.teacher, cfg.exploit_steps)
    val_weights = np.where(val_target, val_weights, 0.0).astype(np.float32)
    prev = previous_actions(demos)
    info = {
        "demo_folders": folders,
        "train_episodes": demos.num_episodes,
        "train_steps": demos.num_steps,
        "val_episodes": val.num_episodes,
        "inflection_coef": coef,
        "load_seconds": load_seconds,
        "stop_owner": cfg.stop_owner,
        "exploit_steps": cfg.exploit_steps,
        "target_steps": int(target.sum()),
        "teacher_steps": None if demos.teacher is None else int(demos.teacher.sum()),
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
    writer = run.tensorboard(purge_step=state.frames if path is not None else None)
    bar = ProgressLine("il", total_updates, state.update, unit="updates", enabled=cfg.progress)
    window: list[dict[str, float]] = []
    t0 = time.perf_counter()
    seconds_before = state.train_seconds
    policy.train()
    while state.update < total_updates:
        if stop:
            writer.close()
            saved = _save(run, policy, optimizer, cfg, pcfg, state, curve, hidden, info)
            raise Interrupted(stop.signum, saved, f"update {state.update}")
        if state.chunk >= layout.num_chunks // cfg.chunk_len:
            state.epoch += 1
            state.chunk = 0
            layout = layout_of(state.epoch)
            hidden = policy.initial_hidden(cfg.num_streams)
        b = batch(demos, layout, weights, prev, state.chunk, cfg.chunk_len, device)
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
        state.frames += int((b["valid"]).sum())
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
                for exploit in (False, True) if explorer_may_stop(cfg.stop_owner) else (True,):
                    row.update(closed_loop(policy, cfg, exploit, cfg.eval_episodes))
            curve.append(row)
            log_row(writer, row, int(row["frames"]), skip=("update", "frames", "epoch"))
            bar.update(state.update, _line(row))
            run.write_curve(curve)
        if state.update % cfg.ckpt_every == 0 or state.update == total_updates:
            _save(run, policy, optimizer, cfg, pcfg, state, curve, hidden, info)
    writer.close()
    bar.close()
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
        "device": str(device),
    }
    run.write_json("summary.json", summary)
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
    run: RunDir,
    policy: RecurrentActorCritic,
    optimizer: torch.optim.Optimizer,
    cfg: ILConfig,
    pcfg: PolicyConfig,
    state: State,
    curve: list[dict[str, float]],
    hidden: torch.Tensor,
    info: dict[str, Any],
) -> Path | None:
    config = asdict(cfg)
    ckpt = checkpoint_state(
        CHECKPOINT_KIND,
        __version__,
        config,
        policy,
        optimizer,
        step=state.update,
        frames=state.frames,
        il_config=config,  # the key older readers look for
        policy_config=asdict(pcfg),
        state=asdict(state),
        curve=curve,
        hidden=hidden,
        info=info,
        stop_owner=cfg.stop_owner,
        embodiment=demos_embodiment(cfg.demos).to_dict(),
    )
    return run.save(ckpt, state.update)


def _line(row: dict[str, float]) -> str:
    parts = [f"frames {int(row['frames'])}"]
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
    names = " + ".join(Path(d).name for d in [cfg.demos, *cfg.extra_demos])
    fig.suptitle(f"behaviour cloning, {cfg.preset} preset, demos {names}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str]) -> int:
    cfg = tyro.cli(ILConfig, args=argv)
    try:
        summary = train(cfg)
    except (CheckpointError, Interrupted) as exc:
        print(f"xgx il: {exc}", file=sys.stderr)
        return exc.exit_code if isinstance(exc, Interrupted) else 1
    sys.stdout.write(json.dumps(summary) + "\n")
    return 0
