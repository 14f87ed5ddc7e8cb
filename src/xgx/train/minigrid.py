"""Train PPO or XGX on a MiniGrid task: the paper's 2D diagnostic (section "Diagnostic Task").

`train_run` is one CleanRL-style top-to-bottom loop: seed, make envs, build agent, allocate
storage, then per update: collect (the exploit planner overrides the explorer while the goal is
in view, for `algo="xgx"`), GAE + PPO update, log, checkpoint. The `xgx minigrid` command (every
(algo, seed) pair, evaluations, plot, summary) is `xgx.train.minigrid_cmd`.

Frames are environment steps summed over the vector envs; the budget `frames` is reached
exactly: every rollout is `num_steps` long but the last, which is cut to the steps left
(ceil(frames left / num_envs): exact whenever num_envs divides them, as in the committed runs;
see `xgx.train.rl` for why the batch stays rectangular). A resumed run may use another
`num_envs`/`num_steps`; the settings that define the agent and its task may not change
(`FIXED_ON_RESUME`, refused by name before anything is written). The training-return curve is
the mean return of the last `return_window` finished training episodes (whatever acted in them).

The run folder is `xgx.utils.runs`'s: config.yaml, ckpt/ckpt_{frames}.pt, latest.pt (model,
optimiser, update, frames, curve, return window, RNG state), curve.csv, result.json, TensorBoard.
"""

from __future__ import annotations

import math
import random
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from xgx import __version__
from xgx.algo.ppo import PPOConfig, ppo_update
from xgx.algo.rollout import Collector, Proposal, no_teacher
from xgx.envs.minigrid import make_vector_env
from xgx.exploit.grid_bfs import plan_actions
from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.grid_encoder import GridEncoder
from xgx.utils.checkpoint import (
    CheckpointError,
    checkpoint_state,
    fixed_on_resume,
    read_checkpoint,
    set_rng_state,
)
from xgx.utils.config import check_literals, require_positive
from xgx.utils.device import Device, resolve_device
from xgx.utils.procs import Interrupted, StopFlag
from xgx.utils.runlog import log_row
from xgx.utils.runs import RunDir

CHECKPOINT_KIND = "xgx-minigrid"
Algo = Literal["ppo", "xgx"]
CURVE_FIELDS = (
    "update",
    "frames",
    "train_return",
    "episodes",
    "window_full",
    "teacher_fraction",
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clipfrac",
    "teacher_approx_kl",
    "teacher_clipfrac",
    "explore_approx_kl",
    "explore_clipfrac",
    "explained_variance",
    "grad_norm",
    "steps_per_s",
)


def minigrid_ppo() -> PPOConfig:
    """PPO for MiniGrid: the settings of the MiniGrid baselines (rl-starter-files), the same for
    PPO and XGX. The paper gives none for this experiment."""
    return PPOConfig(
        lr=7e-4,
        adam_eps=1e-8,
        num_minibatches=4,
        entropy_coef=0.01,
        max_grad_norm=0.5,
    )


@dataclass
class RunConfig:
    """One training run: one algorithm, one seed, one task."""

    env: str = "empty"
    """`empty`, `fourrooms`, `lava` or any MiniGrid id."""
    algo: Algo = "xgx"
    """`ppo`: the explorer acts everywhere; `xgx`: the exploit planner acts while the goal is in view."""
    seed: int = 0
    """Seeds torch, numpy and the environments."""
    frames: int = 500_000
    """Training budget in environment steps."""
    num_envs: int = 16
    """Parallel environments."""
    num_steps: int = 128
    """Rollout length per environment per update."""
    hidden_size: int = 64
    """GRU width."""
    full_action_space: bool = False
    """Keep MiniGrid's 7 actions instead of left/right/forward."""
    ppo: PPOConfig = field(default_factory=minigrid_ppo)
    eval_episodes: int = 100
    """Episodes per evaluation mode at the end (0 skips evaluation)."""
    checkpoint_every: int = 25
    """Updates between checkpoints (0: only at the end)."""
    return_window: int = 100
    """Finished episodes averaged in the training-return curve."""
    torch_threads: int = 1
    """Torch intra-op threads (1 is fastest for these tiny models)."""
    device: Device = "cpu"
    """Policy and learner: cpu (the default: these models are too small to gain from a GPU),
    cuda, or auto (cuda if torch sees a GPU)."""
    tensorboard: bool = True
    """Write TensorBoard events."""


# what a resumed run may not change: the agent's architecture, its task and its random streams
FIXED_ON_RESUME = ("env", "algo", "seed", "hidden_size", "full_action_space")
CHECKPOINT_KEYS = frozenset({"model", "optimizer", "update", "frames", "config"})


def validate(cfg: RunConfig) -> RunConfig:
    """`ValueError` naming the first setting that makes no sense; returns `cfg`."""
    check_literals(cfg)
    require_positive(cfg, ("frames", "num_envs", "num_steps", "hidden_size", "return_window"))
    require_positive(cfg, ("torch_threads",))
    require_positive(cfg.ppo, ("epochs", "num_minibatches", "lr"), prefix="ppo.")
    for name in ("eval_episodes", "checkpoint_every"):
        if getattr(cfg, name) < 0:
            raise ValueError(f"--{name.replace('_', '-')} must not be negative")
    return cfg


def set_seed(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def obs_to_tensor(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(np.asarray(v)) for k, v in obs.items()}


def build_policy(cfg: RunConfig, num_actions: int) -> RecurrentActorCritic:
    encoder = GridEncoder()
    return RecurrentActorCritic(encoder, encoder.feature_dim, num_actions, cfg.hidden_size)


def run_name(cfg: RunConfig) -> str:
    return f"{cfg.env}__{cfg.algo}__{cfg.seed}"


# ---------------------------------------------------------------- checkpoints


def save_checkpoint(
    run: RunDir,
    policy: RecurrentActorCritic,
    optimizer: torch.optim.Optimizer,
    cfg: RunConfig,
    update: int,
    frames: int,
    curve: list[dict[str, float]],
    returns_window: deque[float],
) -> Path | None:
    """`ckpt/ckpt_{frames}.pt` and `latest.pt` (written atomically)."""
    state = checkpoint_state(
        CHECKPOINT_KIND,
        __version__,
        asdict(cfg),
        policy,
        optimizer,
        step=update,
        frames=frames,
        update=update,
        curve=curve,
        returns_window=list(returns_window),
    )
    return run.save(state, frames)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint written by `save_checkpoint`; a one-line error if it is not one."""
    return read_checkpoint(path, CHECKPOINT_KEYS)


def check_resumable(state: dict[str, Any], cfg: RunConfig, path: Path) -> None:
    if state.get("kind", CHECKPOINT_KIND) != CHECKPOINT_KIND:
        raise CheckpointError(f"{path} is a {state['kind']!r} checkpoint, not {CHECKPOINT_KIND!r}")
    fixed_on_resume(state["config"], asdict(cfg), FIXED_ON_RESUME, str(path))


# ---------------------------------------------------------------- one run


def planner_proposals(obs: dict[str, np.ndarray]) -> Proposal:
    """XGX's teacher on MiniGrid: the planner's action where the goal is in view and reachable
    through seen cells (`xgx.exploit.grid_bfs`), as a boolean mask."""
    planned = torch.from_numpy(plan_actions(obs["image"]))
    mask = planned >= 0
    return Proposal(planned.clamp_min(0), mask)


def train_run(
    cfg: RunConfig,
    run_dir: Path,
    resume: bool | str | None = False,
    progress: Callable[[int], None] | None = None,
    overwrite: bool = False,
    stop: StopFlag | None = None,
    lock: bool = True,
) -> dict[str, Any]:
    """Train one run into `run_dir`; returns its result (curve, evaluation, timing).

    `resume`: True (the folder's latest.pt) or a checkpoint path; `overwrite` empties an existing
    folder; otherwise a non-empty folder is refused (`xgx.utils.runs.RunDir`). `lock=False`
    when the caller already holds the folder's lock (`xgx minigrid` locks all its runs). A set
    `stop` flag ends the run after the current update with a checkpoint (`Interrupted`)."""
    validate(cfg)
    device = resolve_device(cfg.device)
    torch.set_num_threads(cfg.torch_threads)
    run = RunDir.open(run_dir, resume, overwrite, locked_by_caller=not lock)
    try:
        return _train_run(cfg, run, progress, stop if stop is not None else StopFlag(), device)
    finally:
        run.close()


def _train_run(
    cfg: RunConfig,
    run: RunDir,
    progress: Callable[[int], None] | None,
    stop: StopFlag,
    device: torch.device,
) -> dict[str, Any]:
    set_seed(cfg.seed)
    envs = make_vector_env(cfg.env, cfg.num_envs, cfg.full_action_space)
    num_actions = int(envs.single_action_space.n)  # type: ignore[attr-defined]
    policy = build_policy(cfg, num_actions).to(device)
    optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.ppo.lr, eps=cfg.ppo.adam_eps)

    update, frames = 0, 0
    curve: list[dict[str, float]] = []
    returns_window: deque[float] = deque(maxlen=cfg.return_window)
    path = run.resume_checkpoint()
    if path is not None:  # read and checked before anything in the folder is rewritten
        state = run.load_resume(CHECKPOINT_KEYS)
        check_resumable(state, cfg, path)
        policy.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        update, frames, curve = state["update"], state["frames"], state["curve"]
        returns_window.extend(state["returns_window"])
        set_rng_state(state["rng"])
    run.write_config(asdict(cfg))
    # fresh episodes on resume, seeded by the update so a resumed run is itself reproducible
    env_seed = cfg.seed * 100_003 + update * 1_009
    obs_np, _ = envs.reset(seed=[env_seed + i for i in range(cfg.num_envs)])
    teacher = planner_proposals if cfg.algo == "xgx" else None
    collector = Collector.start(envs, obs_np, policy, cfg.num_steps, teacher=teacher)
    writer = run.tensorboard(frames if path is not None else None) if cfg.tensorboard else None
    ep_return = np.zeros(cfg.num_envs)
    learner_seconds = 0.0
    start_time = time.perf_counter()
    start_frames = frames

    while frames < cfg.frames:
        if stop:
            envs.close()
            saved = save_checkpoint(
                run, policy, optimizer, cfg, update, frames, curve, returns_window
            )
            raise Interrupted(stop.signum, saved, f"{frames} frames of {run.path.name}")
        t0 = time.perf_counter()
        steps = max(1, min(cfg.num_steps, math.ceil((cfg.frames - frames) / cfg.num_envs)))
        episodes = 0
        for step in collector.collect(steps):
            ep_return += step.reward
            for i in np.flatnonzero(step.terminated | step.truncated):
                returns_window.append(float(ep_return[i]))
                ep_return[i] = 0.0
                episodes += 1
        rollout = collector.finish(steps)
        t1 = time.perf_counter()
        stats = ppo_update(policy, optimizer, rollout, cfg.ppo)
        collector.after_update(rollout)
        learner_seconds += time.perf_counter() - t1
        update += 1
        frames += steps * cfg.num_envs
        row = {
            "update": update,
            "frames": frames,
            "train_return": float(np.mean(returns_window)) if returns_window else 0.0,
            "episodes": episodes,
            "window_full": int(len(returns_window) == cfg.return_window),
            **{k: stats[k] for k in CURVE_FIELDS if k in stats},
            "steps_per_s": steps * cfg.num_envs / (time.perf_counter() - t0),
        }
        curve.append(row)
        log_row(writer, row, frames)
        if progress is not None:
            progress(steps * cfg.num_envs)
        if cfg.checkpoint_every and update % cfg.checkpoint_every == 0 and frames < cfg.frames:
            save_checkpoint(run, policy, optimizer, cfg, update, frames, curve, returns_window)

    wall = time.perf_counter() - start_time
    save_checkpoint(run, policy, optimizer, cfg, update, frames, curve, returns_window)
    run.write_curve(curve, CURVE_FIELDS)
    result: dict[str, Any] = {
        "name": run_name(cfg),
        "env": cfg.env,
        "algo": cfg.algo,
        "seed": cfg.seed,
        "frames": frames,
        "budget_frames": cfg.frames,
        "train_wall_s": wall,
        "train_steps_per_s": (frames - start_frames) / wall if wall > 0 else float("nan"),
        # this call's training seconds by part (`xgx.algo.rollout.RolloutTimes`, and PPO)
        "train_seconds_by_part": {**asdict(collector.times), "learner_s": learner_seconds},
        "curve": curve,
    }
    if cfg.eval_episodes > 0:
        result["eval"] = {
            "policy+exploit": evaluate(policy, cfg, cfg.eval_episodes, use_exploit=True),
            "policy": evaluate(policy, cfg, cfg.eval_episodes, use_exploit=False),
        }
    run.write_json("result.json", {k: v for k, v in result.items() if k != "curve"})
    if writer is not None:
        for mode, ev in result.get("eval", {}).items():
            writer.add_scalar(f"eval/return_{mode.replace('+', '_')}", ev["return_mean"], frames)
        writer.close()
    envs.close()
    return result


# ---------------------------------------------------------------- evaluation


@torch.no_grad()
def evaluate(
    policy: RecurrentActorCritic,
    cfg: RunConfig,
    episodes: int,
    use_exploit: bool,
    seed_offset: int = 1_000_003,
    num_envs: int = 8,
) -> dict[str, float]:
    """Mean return over `episodes` fresh episodes (layouts seeded apart from training), the
    policy sampling its actions; with `use_exploit` the planner acts while the goal is in view.

    Each env contributes the same number of episodes, so short episodes are not over-counted.
    """
    num_envs = min(num_envs, episodes)
    quota = [episodes // num_envs + (i < episodes % num_envs) for i in range(num_envs)]
    envs = make_vector_env(cfg.env, num_envs, cfg.full_action_space)
    obs_np, _ = envs.reset(seed=[cfg.seed * 7919 + seed_offset + i for i in range(num_envs)])
    device = policy.device
    hidden = policy.initial_hidden(num_envs)
    start = torch.ones(num_envs, dtype=torch.bool, device=device)
    prev = torch.zeros(num_envs, dtype=torch.long, device=device)
    ep_return, ep_len, ep_teacher = np.zeros(num_envs), np.zeros(num_envs), np.zeros(num_envs)
    returns: list[float] = []
    lengths: list[float] = []
    teacher_frac: list[float] = []
    done_count = [0] * num_envs
    generator = torch.Generator().manual_seed(cfg.seed + seed_offset)
    while sum(done_count) < episodes:
        obs = {k: v.to(device) for k, v in obs_to_tensor(obs_np).items()}
        logits, _, hidden = policy.forward_step(obs, hidden, start, prev)
        probs = torch.softmax(logits, -1).cpu()  # sampled on the CPU, whatever the device
        sampled = torch.multinomial(probs, 1, generator=generator).squeeze(-1)
        proposal = planner_proposals(obs_np) if use_exploit else no_teacher(num_envs)
        executed = torch.where(proposal.mask, proposal.actions, sampled)
        obs_np, reward, terminated, truncated, _ = envs.step(executed.numpy())
        ep_return += reward
        ep_len += 1
        ep_teacher += proposal.mask.numpy()
        done = terminated | truncated
        for i in np.flatnonzero(done):
            if done_count[i] < quota[i]:
                returns.append(float(ep_return[i]))
                lengths.append(float(ep_len[i]))
                teacher_frac.append(float(ep_teacher[i] / ep_len[i]))
                done_count[i] += 1
            ep_return[i] = ep_len[i] = ep_teacher[i] = 0.0
        start = torch.as_tensor(done).to(device)
        prev = executed.to(device)
    envs.close()
    r = np.array(returns)
    return {
        "episodes": len(r),
        "return_mean": float(r.mean()),
        "return_std": float(r.std()),
        "success": float((r > 0).mean()),
        "length_mean": float(np.mean(lengths)),
        "teacher_fraction": float(np.mean(teacher_frac)),
    }


def main(argv: list[str]) -> int:
    """`xgx minigrid` (`xgx.train.minigrid_cmd.main`)."""
    from xgx.train.minigrid_cmd import main as command

    return command(argv)
