"""`xgx train`: RL fine-tuning of the ObjectNav explorer with PPO or XGX, on one or many processes.

`--mode xgx` runs the switch and the exploit module in every environment worker
(`xgx.agents.guided`); where the exploit module has an action it is executed and stored as a
teacher step with the policy's log-probability of it (DESIGN section 6; `--ppo.teacher-logprob`
chooses the ratio's denominator), and the GRU runs on every step with the executed action as the
previous action. `--mode ppo` is the baseline: the policy acts everywhere. Both start from the
same imitation checkpoint (`--il-checkpoint`) and follow PIRLNav's schedule: the actor is frozen
(learning rate 0) for `critic_warmup_updates` while the critic learns, then its learning rate
ramps linearly to `actor_lr` over `actor_ramp_updates`.

Multi-process: launch with `torchrun --nproc_per_node K -m xgx.cli train ...`; every process
steps its own `num_envs` environments, gradients are averaged across processes after every
backward pass (`xgx.algo.distributed`), stragglers are preempted (`sync_fraction`), and process 0
writes logs and checkpoints. K = 1 needs no torchrun. `total_frames` counts all processes'
environment steps. Environments run in subprocesses (`vector=async`, one core each with
`LP_NUM_THREADS=1`) or in the learner's process (`vector=sync`).

Outputs in `run_dir`: `curve.csv` (one row per update: frames, steps/s, env vs learner seconds,
episode success/SPL/coverage, teacher fraction, explore/exploit/fallback steps, PPO stats),
TensorBoard events, `ckpt/ckpt_{update}.pt` and `latest.pt` (`--resume` continues the step
count and the curve from the last checkpoint), `summary.json`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
import tyro

from xgx import __version__
from xgx.algo import bootstrap
from xgx.algo.distributed import Distributed
from xgx.algo.ppo import PPOConfig, ppo_update
from xgx.algo.storage import RolloutStorage
from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.objectnav_net import PRESETS, PolicyConfig, build_objectnav_policy
from xgx.utils.checkpoint import CheckpointError, read_checkpoint, write_checkpoint
from xgx.utils.runlog import tensorboard_writer, write_curve

CHECKPOINT_KIND = "xgx-rl"
POLICY_KEYS = ("rgb", "depth", "objectgoal", "gps", "compass")
EPISODE_KEYS = (
    "ep_success",
    "ep_spl",
    "ep_soft_spl",
    "ep_steps",
    "ep_coverage",
    "ep_exploit_steps",
    "ep_fallback_steps",
    "ep_switched",
)


def objectnav_ppo() -> PPOConfig:
    """PIRLNav's fine-tuning PPO (2 epochs, 2 minibatches, clip 0.2, grad norm 0.2); `lr` is the
    critic's, `TrainConfig.actor_lr` the actor's."""
    return PPOConfig(epochs=2, num_minibatches=2, lr=2.5e-4, entropy_coef=1e-4, max_grad_norm=0.2)


@dataclass
class TrainConfig:
    """RL fine-tuning on ObjectNav (PPO or XGX), one or many processes (torchrun)."""

    mode: Literal["ppo", "xgx"] = "xgx"
    """xgx: the exploit module acts (teacher-forced) in exploit states; ppo: the policy alone"""
    il_checkpoint: str | None = None
    """start from this `xgx il` (or `xgx train`) checkpoint; none: a fresh `preset` policy"""
    preset: str = "cpu"
    """policy preset when not starting from a checkpoint"""
    split: str = "train"
    dataset: str | None = None
    """episode file (json.gz); overrides --split"""
    camera: str = "128"
    num_envs: int = 4
    """environments per process"""
    vector: Literal["async", "sync"] = "async"
    """environments in subprocesses (async) or in this process (sync)"""
    rollout_steps: int = 64
    total_frames: int = 100_000
    """environment steps over all processes"""
    ppo: PPOConfig = field(default_factory=objectnav_ppo)
    actor_lr: float = 2.5e-5
    """the actor's learning rate after the ramp"""
    critic_warmup_updates: int = 10
    """updates with the actor frozen"""
    actor_ramp_updates: int = 20
    """updates over which the actor's learning rate ramps from 0 to actor_lr"""
    delta_m: float = 2.5
    """switch distance of the exploit module (xgx mode)"""
    exploit_rules: str = "default"
    """the exploit module's rules in xgx mode: 'default' or 'paper'
    (`xgx.exploit.module.exploit_config`)"""
    sync_fraction: float = 0.6
    """DD-PPO preemption: stop collecting once this fraction of processes finished (1: never)"""
    min_rollout_fraction: float = 0.25
    """a process collects at least this fraction of rollout_steps before it can be preempted"""
    ckpt_every: int = 10
    """updates between checkpoints"""
    run_dir: str = "runs/train/xgx"
    resume: bool = False
    seed: int = 0
    threads: int = 1
    """torch threads per process"""
    max_episode_steps: int = 500
    record_digests: bool = False
    """write a hash of the parameters after every update (multi-process tests)"""
    progress: bool = True


# ------------------------------------------------------------------------------ environments


def _make_env(cfg: TrainConfig, seed: int) -> Callable[[], Any]:
    def make() -> Any:
        os.environ.setdefault("MUJOCO_GL", "egl")
        if cfg.vector == "async":
            os.environ["LP_NUM_THREADS"] = "1"
        from xgx.agents.guided import GuidedObjectNav
        from xgx.envs.objectnav import dataset as ds
        from xgx.envs.objectnav.env import ObjectNavEnv
        from xgx.exploit.module import exploit_config
        from xgx.exploit.switch import SwitchConfig

        path = cfg.dataset or str(ds.default_split(cfg.split))
        env = ObjectNavEnv(
            dataset_path=path,
            camera=cfg.camera,
            max_steps=cfg.max_episode_steps,
            episode_order="random",
        )
        return GuidedObjectNav(
            env,
            propose=cfg.mode == "xgx",
            switch=SwitchConfig(delta_m=cfg.delta_m),
            exploit=exploit_config(cfg.exploit_rules),
        )

    return make


def make_envs(cfg: TrainConfig, rank: int) -> tuple[Any, list[int]]:
    """The process's vector env (auto-reset in the same step) and its envs' global indices."""
    from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

    first = rank * cfg.num_envs
    ids = list(range(first, first + cfg.num_envs))
    thunks = [_make_env(cfg, cfg.seed * 100_003 + i) for i in ids]
    if cfg.vector == "async":
        envs: Any = AsyncVectorEnv(
            thunks, autoreset_mode=AutoresetMode.SAME_STEP, context="spawn", shared_memory=True
        )
    else:
        envs = SyncVectorEnv(thunks, autoreset_mode=AutoresetMode.SAME_STEP)
    return envs, ids


def policy_obs(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(np.asarray(obs[k])) for k in POLICY_KEYS}


# ------------------------------------------------------------------------------ the policy


def load_start(cfg: TrainConfig) -> tuple[RecurrentActorCritic, PolicyConfig]:
    from xgx.agents.policy_agent import load_policy

    if cfg.il_checkpoint is None:
        pcfg = PRESETS[cfg.preset]()
        return build_objectnav_policy(pcfg), pcfg
    return load_policy(cfg.il_checkpoint)


def make_optimizer(policy: RecurrentActorCritic, cfg: TrainConfig) -> torch.optim.Adam:
    """Two groups: the actor (everything but the critic head) and the critic head."""
    critic = list(policy.critic.parameters())
    critic_ids = {id(p) for p in critic}
    actor = [p for p in policy.parameters() if id(p) not in critic_ids]
    return torch.optim.Adam(
        [{"params": actor, "lr": 0.0}, {"params": critic, "lr": cfg.ppo.lr}],
        eps=cfg.ppo.adam_eps,
    )


def actor_lr_at(update: int, cfg: TrainConfig) -> float:
    """PIRLNav: 0 during the critic warm-up, then a linear ramp to `actor_lr`."""
    if update < cfg.critic_warmup_updates:
        return 0.0
    ramp = max(cfg.actor_ramp_updates, 1)
    return cfg.actor_lr * min(1.0, (update - cfg.critic_warmup_updates + 1) / ramp)


def param_digest(policy: torch.nn.Module) -> str:
    h = hashlib.sha256()
    for p in policy.parameters():
        h.update(p.detach().cpu().numpy().tobytes())
    return h.hexdigest()[:16]


# ------------------------------------------------------------------------------ the loop


@dataclass
class Progress:
    update: int = 0
    frames: int = 0
    seconds: float = 0.0


def train(cfg: TrainConfig) -> dict[str, Any]:
    group = Distributed.from_env()
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    run_dir = Path(cfg.run_dir)
    policy, pcfg = load_start(cfg)
    optimizer = make_optimizer(policy, cfg)
    progress = Progress()
    curve: list[dict[str, float]] = []
    if cfg.resume:
        state = read_checkpoint(
            run_dir / "latest.pt", {"kind", "model", "optimizer", "progress", "train_config"}
        )
        _check_resumable(state, cfg, pcfg, run_dir / "latest.pt")
        policy.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        progress = Progress(**state["progress"])
        curve = state["curve"]
    group.broadcast_module(policy)
    if group.is_main:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "config.json").write_text(json.dumps(asdict(cfg), indent=2) + "\n")
    group.barrier()

    envs, env_ids = make_envs(cfg, group.rank)
    obs_np, _ = envs.reset(seed=[cfg.seed * 100_003 + progress.update * 7919 + i for i in env_ids])
    n, t_max = cfg.num_envs, cfg.rollout_steps
    hidden = policy.initial_hidden(n)
    start = torch.ones(n, dtype=torch.bool)
    prev = torch.zeros(n, dtype=torch.long)
    storage = RolloutStorage.allocate(
        t_max, n, policy_obs(obs_np), (policy.num_layers, policy.hidden_size)
    )
    storage.set_first(policy_obs(obs_np), hidden, start, prev)
    frames_per_update = t_max * n * group.world_size
    total_updates = math.ceil(cfg.total_frames / frames_per_update)
    writer = tensorboard_writer(run_dir) if group.is_main else None
    digests: list[str] = []
    t_start = time.perf_counter()
    seconds_before = progress.seconds
    while progress.update < total_updates:
        u = progress.update
        optimizer.param_groups[0]["lr"] = actor_lr_at(u, cfg)
        generators = [
            torch.Generator().manual_seed(cfg.seed * 1_000_003 + u * 997 + i) for i in env_ids
        ]
        t0 = time.perf_counter()
        episodes: list[dict[str, float]] = []
        steps = 0
        env_seconds = 0.0
        policy.eval()
        for t in range(t_max):
            if group.should_preempt(u, t, t_max, cfg.sync_fraction, cfg.min_rollout_fraction):
                break
            with torch.no_grad():
                logits, values, next_hidden = policy.forward_step(
                    policy_obs(obs_np), hidden, start, prev
                )
            probs = torch.softmax(logits, -1)
            sampled = torch.stack(
                [torch.multinomial(probs[i], 1, generator=generators[i])[0] for i in range(n)]
            )
            proposal = torch.as_tensor(np.asarray(obs_np["exploit_action"]), dtype=torch.long)
            teacher = proposal >= 0 if cfg.mode == "xgx" else torch.zeros(n, dtype=torch.bool)
            executed = torch.where(teacher, proposal, sampled)
            logp = torch.log(probs.clamp_min(1e-12))
            te = time.perf_counter()
            obs_np, reward, terminated, truncated, info = envs.step(executed.numpy())
            env_seconds += time.perf_counter() - te
            terminated_t = torch.as_tensor(terminated)
            truncated_t = torch.as_tensor(truncated)
            final_values = bootstrap.final_values(
                policy, info, truncated, next_hidden, executed, POLICY_KEYS
            )
            storage.insert(
                actions=executed,
                logprobs=logp.gather(1, executed[:, None])[:, 0],
                sampled_logprobs=logp.gather(1, sampled[:, None])[:, 0],
                values=values,
                rewards=torch.as_tensor(reward, dtype=torch.float32),
                terminated=terminated_t,
                truncated=truncated_t,
                final_values=final_values,
                teacher=teacher,
                next_obs=policy_obs(obs_np),
                next_hidden=next_hidden,
            )
            episodes += _finished_episodes(info)
            hidden, start, prev = next_hidden, terminated_t | truncated_t, executed
            steps = t + 1
        group.mark_rollout_done(u)
        rollout = storage if steps == t_max else storage.prefix(max(steps, 1))
        with torch.no_grad():
            _, last_values, _ = policy.forward_step(policy_obs(obs_np), hidden, start, prev)
        rollout.values[-1] = last_values
        t1 = time.perf_counter()
        policy.train()
        stats = ppo_update(
            policy,
            optimizer,
            rollout,
            cfg.ppo,
            torch.Generator().manual_seed(cfg.seed + u),
            group if group.active else None,
        )
        rollout.after_update()
        t2 = time.perf_counter()
        if cfg.record_digests:
            digests.append(param_digest(policy))
        teacher_steps = float(rollout.teacher.sum())
        counts = group.sum_floats(
            [float(steps * n), teacher_steps, float(len(episodes))]
            + [sum(e[k] for e in episodes) for k in EPISODE_KEYS]
        )
        progress.update += 1
        progress.frames += int(counts[0])
        progress.seconds = seconds_before + time.perf_counter() - t_start
        row = {
            "update": progress.update,
            "frames": progress.frames,
            "steps_per_s": counts[0] / max(t2 - t0, 1e-9),
            "rollout_seconds": t1 - t0,
            "env_seconds": env_seconds,
            "learner_seconds": t2 - t1,
            "rollout_steps": steps,
            "actor_lr": optimizer.param_groups[0]["lr"],
            "teacher_fraction": counts[1] / max(counts[0], 1.0),
            "episodes": counts[2],
            **{
                k.replace("ep_", "episode_"): (v / counts[2] if counts[2] else float("nan"))
                for k, v in zip(EPISODE_KEYS, counts[3:], strict=True)
            },
            **{k: v for k, v in stats.items() if k not in ("lr", "teacher_fraction")},
        }
        if group.is_main:
            curve.append(row)
            _log(writer, row)
            write_curve(run_dir / "curve.csv", curve)
            if cfg.progress:
                print(_line(row, total_updates), file=sys.stderr, flush=True)
            if progress.update % cfg.ckpt_every == 0 or progress.update == total_updates:
                _save(run_dir, policy, optimizer, cfg, pcfg, progress, curve)
        group.barrier()
    envs.close()
    if cfg.record_digests:
        (run_dir / f"digests_rank{group.rank}.json").write_text(json.dumps(digests) + "\n")
    summary = {
        "run_dir": str(run_dir),
        "mode": cfg.mode,
        "updates": progress.update,
        "frames": progress.frames,
        "seconds": progress.seconds,
        "steps_per_s": progress.frames / max(progress.seconds, 1e-9),
        "world_size": group.world_size,
        "num_envs_per_process": cfg.num_envs,
        "vector": cfg.vector,
        "final": curve[-1] if curve else {},
    }
    if group.is_main:
        if writer is not None:
            writer.close()
        (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    group.barrier()
    group.close()
    return summary


def _finished_episodes(info: dict[str, Any]) -> list[dict[str, float]]:
    final = info.get("final_info")
    if not final or "ep_success" not in final:
        return []
    mask = np.asarray(final.get("_ep_success", np.ones(len(final["ep_success"]), bool)))
    return [{k: float(np.asarray(final[k])[i]) for k in EPISODE_KEYS} for i in np.flatnonzero(mask)]


def _check_resumable(
    state: dict[str, Any], cfg: TrainConfig, pcfg: PolicyConfig, path: Path
) -> None:
    if state["kind"] != CHECKPOINT_KIND:
        raise CheckpointError(f"{path} is a {state['kind']!r} checkpoint, not {CHECKPOINT_KIND!r}")
    saved = state["train_config"]
    if saved.get("mode") != cfg.mode:
        raise CheckpointError(f"{path} was trained with --mode {saved.get('mode')}, not {cfg.mode}")
    if state.get("policy_config") != asdict(pcfg):
        raise CheckpointError(f"{path} holds another policy architecture than --il-checkpoint's")


def _save(
    run_dir: Path,
    policy: RecurrentActorCritic,
    optimizer: torch.optim.Optimizer,
    cfg: TrainConfig,
    pcfg: PolicyConfig,
    progress: Progress,
    curve: list[dict[str, float]],
) -> None:
    write_checkpoint(
        run_dir,
        {
            "kind": CHECKPOINT_KIND,
            "version": __version__,
            "train_config": asdict(cfg),
            "policy_config": asdict(pcfg),
            "model": policy.state_dict(),
            "optimizer": optimizer.state_dict(),
            "progress": asdict(progress),
            "curve": curve,
        },
        progress.update,
    )


def _log(writer: Any, row: dict[str, float]) -> None:
    step = int(row["frames"])
    for key, value in row.items():
        if key in ("update", "frames") or value != value:
            continue
        group = (
            "episode"
            if key.startswith("episode")
            else "perf"
            if key.endswith(("seconds", "per_s")) or key == "rollout_steps"
            else "train"
        )
        writer.add_scalar(f"{group}/{key}", value, step)
    writer.flush()


def _line(row: dict[str, float], total: int) -> str:
    return (
        f"update {int(row['update'])}/{total} frames {int(row['frames'])} "
        f"success {row['episode_success']:.3f} spl {row['episode_spl']:.3f} "
        f"({int(row['episodes'])} eps) teacher {row['teacher_fraction']:.3f} "
        f"{row['steps_per_s']:.0f} steps/s (env {row['env_seconds']:.1f}s, learner "
        f"{row['learner_seconds']:.1f}s)"
    )


# ------------------------------------------------------------------------------ the command


def load_config(argv: list[str]) -> TrainConfig:
    """`--config FILE.yaml` gives defaults (nested `ppo:` allowed); other flags override."""
    args = list(argv)
    default = TrainConfig()
    if "--config" in args:
        i = args.index("--config")
        import yaml

        data = yaml.safe_load(Path(args[i + 1]).read_text()) or {}
        del args[i : i + 2]
        known = {f.name for f in fields(TrainConfig)}
        unknown = set(data) - known
        if unknown:
            raise SystemExit(f"xgx train: unknown keys in {argv[i + 1]}: {sorted(unknown)}")
        ppo = replace(objectnav_ppo(), **data.pop("ppo", {}))
        default = replace(default, ppo=ppo, **data)
    return tyro.cli(TrainConfig, default=default, args=args)


def main(argv: list[str]) -> int:
    cfg = load_config(argv)
    try:
        summary = train(cfg)
    except CheckpointError as exc:
        print(f"xgx train: {exc}", file=sys.stderr)
        return 1
    if int(os.environ.get("RANK", "0")) == 0:
        sys.stdout.write(json.dumps(summary) + "\n")
    return 0
