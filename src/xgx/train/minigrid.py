"""Train PPO or XGX on a MiniGrid task: the paper's 2D diagnostic (section "Diagnostic Task").

`train_run` is one CleanRL-style top-to-bottom loop: seed, make envs, build agent, allocate
storage, then per update: collect (the exploit planner overrides the explorer while the goal is
in view, for `algo="xgx"`), GAE + PPO update, log, checkpoint. `main` is the `xgx minigrid`
command: it trains every (algo, seed) pair, evaluates each twice ("policy + exploit module" and
"policy alone"), then writes a plot and `summary.json`.

Frames are environment steps summed over the vector envs. The training-return curve is the
mean return of the last `return_window` finished training episodes (whatever acted in them).
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import random
import shutil
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
import tyro
import yaml

from xgx import __version__
from xgx.algo import bootstrap
from xgx.algo.ppo import PPOConfig, ppo_update
from xgx.algo.storage import RolloutStorage
from xgx.envs.minigrid import make_vector_env, resolve_env_id
from xgx.exploit.grid_bfs import plan_actions
from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.grid_encoder import GridEncoder
from xgx.utils.checkpoint import read_checkpoint, write_checkpoint
from xgx.utils.runlog import tensorboard_writer, write_curve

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
    tensorboard: bool = True
    """Write TensorBoard events."""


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
    run_dir: Path,
    policy: RecurrentActorCritic,
    optimizer: torch.optim.Optimizer,
    cfg: RunConfig,
    update: int,
    frames: int,
    curve: list[dict[str, float]],
    returns_window: deque[float],
) -> Path:
    """`ckpt/ckpt_{frames}.pt` and `latest.pt` (written atomically)."""
    state = {
        "version": __version__,
        "config": asdict(cfg),
        "model": policy.state_dict(),
        "optimizer": optimizer.state_dict(),
        "update": update,
        "frames": frames,
        "curve": curve,
        "returns_window": list(returns_window),
        "rng": {
            "torch": torch.get_rng_state(),
            "numpy": np.random.get_state(),
            "python": random.getstate(),
        },
    }
    return write_checkpoint(run_dir, state, frames)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint written by `save_checkpoint`; a one-line error if it is not one."""
    return read_checkpoint(path, {"model", "optimizer", "update", "frames", "config"})


# ---------------------------------------------------------------- one run


def _exploit_override(
    algo: Algo, images: np.ndarray, sampled: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Executed actions and the teacher flags: the planner's action where it has one (XGX)."""
    if algo == "ppo":
        return sampled, torch.zeros_like(sampled, dtype=torch.bool)
    planned = torch.from_numpy(plan_actions(images))
    teacher = planned >= 0
    return torch.where(teacher, planned, sampled), teacher


def train_run(
    cfg: RunConfig,
    run_dir: Path,
    resume: bool = False,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Train one run into `run_dir`; returns its result (curve, evaluation, timing)."""
    torch.set_num_threads(cfg.torch_threads)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(asdict(cfg), sort_keys=False))
    set_seed(cfg.seed)

    envs = make_vector_env(cfg.env, cfg.num_envs, cfg.full_action_space)
    num_actions = int(envs.single_action_space.n)  # type: ignore[attr-defined]
    policy = build_policy(cfg, num_actions)
    optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.ppo.lr, eps=cfg.ppo.adam_eps)
    batch = cfg.num_envs * cfg.num_steps
    num_updates = max(1, math.ceil(cfg.frames / batch))  # at least the budget

    update, frames = 0, 0
    curve: list[dict[str, float]] = []
    returns_window: deque[float] = deque(maxlen=cfg.return_window)
    if resume and (run_dir / "latest.pt").exists():
        state = load_checkpoint(run_dir / "latest.pt")
        policy.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        update, frames, curve = state["update"], state["frames"], state["curve"]
        returns_window.extend(state["returns_window"])
        torch.set_rng_state(state["rng"]["torch"])
        np.random.set_state(state["rng"]["numpy"])
        random.setstate(state["rng"]["python"])
    # fresh episodes on resume, seeded by the update so a resumed run is itself reproducible
    env_seed = cfg.seed * 100_003 + update * 1_009
    obs_np, _ = envs.reset(seed=[env_seed + i for i in range(cfg.num_envs)])
    obs = obs_to_tensor(obs_np)
    storage = RolloutStorage.allocate(
        cfg.num_steps, cfg.num_envs, obs, (policy.num_layers, policy.hidden_size)
    )
    storage.set_first(
        obs,
        policy.initial_hidden(cfg.num_envs),
        torch.ones(cfg.num_envs, dtype=torch.bool),
        torch.zeros(cfg.num_envs, dtype=torch.long),
    )
    writer = tensorboard_writer(run_dir) if cfg.tensorboard else None
    ep_return = np.zeros(cfg.num_envs)
    start_time = time.perf_counter()
    start_frames = frames

    while update < num_updates:
        t0 = time.perf_counter()
        episodes = 0
        for t in range(cfg.num_steps):
            hidden, start = storage.hidden[t], storage.episode_start[t]
            sampled, dist, values, next_hidden = policy.act(
                {k: v[t] for k, v in storage.obs.items()}, hidden, start, storage.prev_actions[t]
            )
            executed, teacher = _exploit_override(cfg.algo, obs_np["image"], sampled)
            obs_np, reward, terminated, truncated, info = envs.step(executed.numpy())
            truncated = truncated & ~terminated
            final_values = bootstrap.final_values(policy, info, truncated, next_hidden, executed)
            storage.insert(
                actions=executed,
                logprobs=dist.log_prob(executed),
                sampled_logprobs=dist.log_prob(sampled),
                values=values,
                rewards=torch.as_tensor(reward, dtype=torch.float32),
                terminated=torch.as_tensor(terminated),
                truncated=torch.as_tensor(truncated),
                final_values=final_values,
                teacher=teacher,
                next_obs=obs_to_tensor(obs_np),
                next_hidden=next_hidden,
            )
            ep_return += reward
            for i in np.flatnonzero(terminated | truncated):
                returns_window.append(float(ep_return[i]))
                ep_return[i] = 0.0
                episodes += 1
        with torch.no_grad():
            _, last_values, _ = policy.forward_step(
                {k: v[-1] for k, v in storage.obs.items()},
                storage.hidden[-1],
                storage.episode_start[-1],
                storage.prev_actions[-1],
            )
        storage.values[-1] = last_values
        stats = ppo_update(policy, optimizer, storage, cfg.ppo)
        storage.after_update()
        update += 1
        frames += batch
        row = {
            "update": update,
            "frames": frames,
            "train_return": float(np.mean(returns_window)) if returns_window else 0.0,
            "episodes": episodes,
            "window_full": int(len(returns_window) == cfg.return_window),
            **{k: stats[k] for k in CURVE_FIELDS if k in stats},
            "steps_per_s": batch / (time.perf_counter() - t0),
        }
        curve.append(row)
        if writer is not None:
            _log(writer, row, frames)
        if progress is not None:
            progress(batch)
        if cfg.checkpoint_every and update % cfg.checkpoint_every == 0 and update < num_updates:
            save_checkpoint(run_dir, policy, optimizer, cfg, update, frames, curve, returns_window)

    wall = time.perf_counter() - start_time
    save_checkpoint(run_dir, policy, optimizer, cfg, update, frames, curve, returns_window)
    write_curve(run_dir / "curve.csv", curve, CURVE_FIELDS)
    result: dict[str, Any] = {
        "name": run_name(cfg),
        "env": cfg.env,
        "algo": cfg.algo,
        "seed": cfg.seed,
        "frames": frames,
        "train_wall_s": wall,
        "train_steps_per_s": (frames - start_frames) / wall if wall > 0 else float("nan"),
        "curve": curve,
    }
    if cfg.eval_episodes > 0:
        result["eval"] = {
            "policy+exploit": evaluate(policy, cfg, cfg.eval_episodes, use_exploit=True),
            "policy": evaluate(policy, cfg, cfg.eval_episodes, use_exploit=False),
        }
    (run_dir / "result.json").write_text(
        json.dumps({k: v for k, v in result.items() if k != "curve"}, indent=2)
    )
    if writer is not None:
        for mode, ev in result.get("eval", {}).items():
            writer.add_scalar(f"eval/return_{mode.replace('+', '_')}", ev["return_mean"], frames)
        writer.close()
    envs.close()
    return result


def _log(writer: Any, row: dict[str, float], frames: int) -> None:
    writer.add_scalar("charts/episodic_return", row["train_return"], frames)
    writer.add_scalar("charts/teacher_fraction", row.get("teacher_fraction", 0.0), frames)
    writer.add_scalar("train/steps_per_s", row["steps_per_s"], frames)
    for k in (
        "policy_loss",
        "value_loss",
        "entropy",
        "approx_kl",
        "clipfrac",
        "explained_variance",
    ):
        if k in row:
            writer.add_scalar(f"losses/{k}", row[k], frames)
    for k in (
        "teacher_approx_kl",
        "teacher_clipfrac",
        "explore_approx_kl",
        "explore_clipfrac",
        "grad_norm",
    ):
        if k in row and row[k] == row[k]:
            writer.add_scalar(f"losses/{k}", row[k], frames)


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
    hidden = policy.initial_hidden(num_envs)
    start = torch.ones(num_envs, dtype=torch.bool)
    prev = torch.zeros(num_envs, dtype=torch.long)
    ep_return, ep_len, ep_teacher = np.zeros(num_envs), np.zeros(num_envs), np.zeros(num_envs)
    returns: list[float] = []
    lengths: list[float] = []
    teacher_frac: list[float] = []
    done_count = [0] * num_envs
    generator = torch.Generator().manual_seed(cfg.seed + seed_offset)
    mode: Algo = "xgx" if use_exploit else "ppo"  # who acts while the goal is in view
    while sum(done_count) < episodes:
        logits, _, hidden = policy.forward_step(obs_to_tensor(obs_np), hidden, start, prev)
        sampled = torch.multinomial(torch.softmax(logits, -1), 1, generator=generator).squeeze(-1)
        executed, teacher = _exploit_override(mode, obs_np["image"], sampled)
        obs_np, reward, terminated, truncated, _ = envs.step(executed.numpy())
        ep_return += reward
        ep_len += 1
        ep_teacher += teacher.numpy()
        done = terminated | truncated
        for i in np.flatnonzero(done):
            if done_count[i] < quota[i]:
                returns.append(float(ep_return[i]))
                lengths.append(float(ep_len[i]))
                teacher_frac.append(float(ep_teacher[i] / ep_len[i]))
                done_count[i] += 1
            ep_return[i] = ep_len[i] = ep_teacher[i] = 0.0
        start = torch.as_tensor(done)
        prev = executed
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


# ---------------------------------------------------------------- the command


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
    """Training budget per run, in environment steps."""
    out_dir: Path = Path("runs/minigrid")
    """Experiment folder; runs go to OUT_DIR/{env}__{algo}__{seed}/."""
    resume: bool = False
    """Continue each run from its latest.pt."""
    overwrite: bool = False
    """Delete existing run folders instead of refusing to start."""
    jobs: int = 1
    """Runs trained in parallel processes."""
    run: RunConfig = field(default_factory=RunConfig)
    """Options shared by every run (env, algo, seed and frames above take precedence)."""


def _run_worker(args: tuple[RunConfig, Path, bool, Any]) -> dict[str, Any]:
    cfg, run_dir, resume, queue = args
    return train_run(cfg, run_dir, resume, progress=lambda n: queue.put((run_name(cfg), n)))


def main(argv: list[str]) -> int:
    cmd = tyro.cli(MiniGridCommand, args=argv)
    resolve_env_id(cmd.env)
    runs = [
        replace(cmd.run, env=cmd.env, algo=algo, seed=seed, frames=cmd.frames)
        for algo in cmd.algo
        for seed in cmd.seeds
    ]
    for cfg in runs:
        run_dir = cmd.out_dir / run_name(cfg)
        if run_dir.exists() and not cmd.resume:
            if not cmd.overwrite:
                raise SystemExit(f"xgx: {run_dir} exists: pass --resume to continue or --overwrite")
            shutil.rmtree(run_dir)
    results = _train_all(runs, cmd)
    from xgx.eval.minigrid_report import plot_returns, summarise

    summary = summarise(results)
    stem = cmd.env.replace("/", "_")
    cmd.out_dir.mkdir(parents=True, exist_ok=True)
    summary_path = cmd.out_dir / f"summary_{stem}.json"
    summary_path.write_text(json.dumps(summary, indent=2))
    plot_path = plot_returns(
        results, cmd.out_dir / f"return_{stem}.png", title=resolve_env_id(cmd.env)
    )
    _print_table(summary)
    print(f"plot: {plot_path}\nsummary: {summary_path}")
    return 0


def _train_all(runs: list[RunConfig], cmd: MiniGridCommand) -> list[dict[str, Any]]:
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
                train_run(c, cmd.out_dir / run_name(c), cmd.resume, advancer(run_name(c)))
                for c in runs
            ]
        ctx = mp.get_context("spawn")
        with ctx.Manager() as manager, ProcessPoolExecutor(cmd.jobs, mp_context=ctx) as pool:
            queue = manager.Queue()
            futures = [
                pool.submit(_run_worker, (c, cmd.out_dir / run_name(c), cmd.resume, queue))
                for c in runs
            ]
            while not all(f.done() for f in futures):
                while not queue.empty():
                    advance(*queue.get())
                time.sleep(0.2)
            while not queue.empty():
                advance(*queue.get())
            return [f.result() for f in futures]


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
