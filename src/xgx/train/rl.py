"""`xgx train`: RL fine-tuning of the ObjectNav explorer with PPO or XGX, on one or many processes.

`--mode xgx` runs the switch and the exploit module in every environment worker
(`xgx.agents.guided`); where the exploit module has an action it is executed and stored as a
teacher step with the policy's log-probability of it (DESIGN section 6; `--ppo.teacher-logprob`
chooses the ratio's denominator), and the GRU runs on every step with the executed action as the
previous action. `--mode ppo` is the baseline: the policy acts everywhere. Both start from the
same imitation checkpoint (`--il-checkpoint`) and follow PIRLNav's schedule: the actor is frozen
(learning rate 0) for `critic_warmup_updates` while the critic learns, then its learning rate
ramps linearly to `actor_lr` over `actor_ramp_updates`. The critic head of a run from an IL
checkpoint starts at zero (`start.critic_init`: behaviour cloning never trains it), and
`ppo.anchor_coef` > 0 adds a KL anchor to the start policy (`xgx.algo.anchor`, the `anchor_kl`
column of curve.csv). The config is `xgx.train.rl_config`;
where a run starts (a new policy, or a checkpoint checked before resuming) `xgx.train.rl_start`.

Multi-process: launch with `torchrun --nproc_per_node K -m xgx.cli train ...`; every process
steps its own `num_envs` environments, gradients are averaged across processes after every
backward pass (`xgx.algo.distributed`), stragglers are preempted (`sync_fraction`), and process 0
owns the run folder (lock, logs, checkpoints). K = 1 needs no torchrun. Environments run in
subprocesses (`vector=async`, one core each with `LP_NUM_THREADS=1`, killed with the trainer
even on SIGKILL) or in the learner's process (`vector=sync`).

The budget is frames: `total_frames` counts all processes' environment steps, and the loop runs
while fewer have been collected, whatever the env count was when the checkpoint was written.
Each update's rollout is `rollout_steps` long except the last, which is shortened to the fewest
steps that reach the budget: ceil(remaining / (num_envs x processes)). The budget is reached
exactly when num_envs x processes divides the remaining frames (the committed configs, and any
resume whose env count divides what is left); otherwise the last vector step overshoots by fewer
than num_envs x processes frames, and the true count is recorded. This keeps every PPO batch a
(T, N) block of consecutive steps per environment, bootstrapped from the critic at the cut as
DD-PPO's preempted rollouts are (dropping some environments' last step instead would leave
ragged sequences that the recurrent minibatches and GAE do not take).

Outputs in `run_dir` (`xgx.utils.runs`): `config.yaml`, `curve.csv` (one row per update: frames,
steps/s, env vs learner seconds, episode success/SPL/coverage, teacher fraction, PPO stats),
TensorBoard events (`charts/`, `losses/`, `train/`), `ckpt/ckpt_{frames}.pt` and `latest.pt`
(model, optimiser, progress, curve, RNG state, config, version; `--resume` continues them,
`--resume PATH` from another checkpoint), `summary.json`. SIGINT/SIGTERM save a checkpoint and
stop with one line.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from xgx import __version__
from xgx.algo.anchor import PolicyAnchor
from xgx.algo.distributed import Distributed
from xgx.algo.ppo import ppo_update
from xgx.algo.rollout import Collector, Proposal, RolloutTimes, Transition
from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.objectnav_net import PolicyConfig
from xgx.policy.stop import unlearned_teacher_actions
from xgx.task.embodiment import embodiment_preset
from xgx.train.rl_config import (
    CHECKPOINT_KIND,
    ScheduleConfig,
    TrainConfig,
    load_config,
    objectnav_ppo,
    validate,
)
from xgx.train.rl_start import Progress, load_start, on_every_rank, open_run
from xgx.train.timing import SIM_SECONDS, WORKER_SECONDS, env_part_seconds
from xgx.utils.checkpoint import CheckpointError, checkpoint_state, set_rng_state
from xgx.utils.device import resolve_device
from xgx.utils.procs import Interrupted, StopFlag, child_init, stop_on_signals
from xgx.utils.runlog import ProgressLine, log_row
from xgx.utils.runs import RunDir

__all__ = ["TrainConfig", "load_config", "main", "objectnav_ppo", "train"]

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


# ------------------------------------------------------------------------------ environments


def _make_env(cfg: TrainConfig, parent_pid: int) -> Callable[[], Any]:
    def make() -> Any:
        os.environ.setdefault("MUJOCO_GL", "egl")
        if cfg.rollout.vector == "async":
            os.environ["LP_NUM_THREADS"] = "1"
            if os.getpid() != parent_pid:  # an env process (gymnasium also builds one here)
                child_init(parent_pid)
        from xgx.agents.guided import GuidedObjectNav
        from xgx.envs.objectnav import dataset as ds
        from xgx.envs.objectnav.env import ObjectNavEnv
        from xgx.envs.objectnav.reward import with_reward
        from xgx.exploit.handover import handover
        from xgx.train.timing import StepSeconds

        embodiment = embodiment_preset(cfg.env.embodiment)
        radius = embodiment.agent_radius_m
        path = cfg.env.dataset or str(ds.default_split(cfg.env.split, agent_radius_m=radius))
        env = ObjectNavEnv(
            dataset_path=path,
            camera=cfg.env.camera,
            embodiment=embodiment,
            max_steps=cfg.env.max_episode_steps,
            episode_order="random",
            scene_repeat_episodes=cfg.env.scene_repeat_episodes,
        )
        paid = with_reward(env, cfg.env.reward)
        e = cfg.exploit
        switch, exploit = handover(e.handover, e.exploit_rules, e.delta_m)
        guided = GuidedObjectNav(
            StepSeconds(paid, SIM_SECONDS),
            propose=cfg.mode == "xgx",
            switch=switch,
            exploit=exploit,
        )
        return StepSeconds(guided, WORKER_SECONDS)

    return make


def make_envs(cfg: TrainConfig, rank: int) -> tuple[Any, list[int]]:
    """The process's vector env (auto-reset in the same step) and its envs' global indices."""
    from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

    n = cfg.rollout.num_envs
    ids = list(range(rank * n, rank * n + n))
    thunks = [_make_env(cfg, os.getpid()) for _ in ids]
    if cfg.rollout.vector == "async":
        envs: Any = AsyncVectorEnv(
            thunks, autoreset_mode=AutoresetMode.SAME_STEP, context="spawn", shared_memory=True
        )
    else:
        envs = SyncVectorEnv(thunks, autoreset_mode=AutoresetMode.SAME_STEP)
    return envs, ids


def wrapper_proposals(obs: dict[str, np.ndarray]) -> Proposal:
    """XGX's teacher on ObjectNav: the guided wrapper's `exploit_action` (computed in the env
    workers, `NO_ACTION` where the explorer acts) as a boolean mask."""
    from xgx.agents.guided import NO_ACTION

    proposed = torch.as_tensor(np.asarray(obs["exploit_action"]), dtype=torch.long)
    mask = proposed != NO_ACTION
    return Proposal(torch.where(mask, proposed, 0), mask)


# ------------------------------------------------------------------------------ the policy


def make_optimizer(policy: RecurrentActorCritic, cfg: TrainConfig) -> torch.optim.Adam:
    """Two groups: the actor (everything but the critic head) and the critic head. Adam's
    fused kernel: the same update to float rounding, 4x faster than the per-tensor loop on CPU
    (1.4 vs 5.3 ms a step for the cpu preset's 1.4M weights)."""
    critic = list(policy.critic.parameters())
    critic_ids = {id(p) for p in critic}
    actor = [p for p in policy.parameters() if id(p) not in critic_ids]
    return torch.optim.Adam(
        [{"params": actor, "lr": 0.0}, {"params": critic, "lr": cfg.ppo.lr}],
        eps=cfg.ppo.adam_eps,
        fused=True,
    )


def actor_lr_at(update: int, schedule: ScheduleConfig) -> float:
    """PIRLNav: 0 during the critic warm-up, then a linear ramp to `actor_lr`."""
    if update < schedule.critic_warmup_updates:
        return 0.0
    ramp = max(schedule.actor_ramp_updates, 1)
    return schedule.actor_lr * min(1.0, (update - schedule.critic_warmup_updates + 1) / ramp)


def rollout_length(remaining_frames: int, frames_per_step: int, rollout_steps: int) -> int:
    """Steps of the next rollout: `rollout_steps`, or the fewest that reach the budget."""
    return max(1, min(rollout_steps, math.ceil(remaining_frames / frames_per_step)))


def param_digest(policy: torch.nn.Module) -> str:
    h = hashlib.sha256()
    for p in policy.parameters():
        h.update(p.detach().cpu().numpy().tobytes())
    return h.hexdigest()[:16]


# ------------------------------------------------------------------------------ the loop


def train(cfg: TrainConfig) -> dict[str, Any]:
    """Train (or resume) the run `cfg` describes; returns its summary. Raises `Interrupted`
    after saving when SIGINT/SIGTERM stop it."""
    validate(cfg)
    device = resolve_device(cfg.run.device)
    group = Distributed.from_env(device)
    torch.set_num_threads(cfg.run.threads)
    torch.manual_seed(cfg.run.seed)
    run, policy, pcfg, state = on_every_rank(group, lambda: open_run(cfg, group))
    policy.to(device)
    try:
        with stop_on_signals() as stop:
            return _train(cfg, group, run, policy, pcfg, state, stop)
    finally:
        run.close()
        group.close()


def _train(
    cfg: TrainConfig,
    group: Distributed,
    run: RunDir,
    policy: RecurrentActorCritic,
    pcfg: PolicyConfig,
    state: dict[str, Any] | None,
    stop: StopFlag,
) -> dict[str, Any]:
    optimizer = make_optimizer(policy, cfg)
    progress = Progress()
    curve: list[dict[str, float]] = []
    if state is not None:
        policy.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        progress = Progress(**state["progress"])
        curve = state["curve"]
        set_rng_state(state.get("rng", {}))  # process 0's streams (sampling is seeded per update)
    group.broadcast_module(policy)
    run.write_config(asdict(cfg))

    envs, env_ids = make_envs(cfg, group.rank)
    seed = cfg.run.seed
    obs_np, _ = envs.reset(seed=[seed * 100_003 + progress.update * 7919 + i for i in env_ids])
    n, t_max = cfg.rollout.num_envs, cfg.rollout.rollout_steps
    teacher = wrapper_proposals if cfg.mode == "xgx" else None
    collector = Collector.start(envs, obs_np, policy, t_max, POLICY_KEYS, teacher)
    # the start policy, with its own GRU state from these fresh episodes on (a resume resets
    # the environments too)
    anchor = (
        PolicyAnchor(load_start(cfg)[0].to(policy.device), n) if cfg.ppo.anchor_coef > 0 else None
    )
    frames_per_step = n * group.world_size
    total = cfg.schedule.total_frames
    writer = run.tensorboard(purge_step=progress.frames if state is not None else None)
    bar = ProgressLine(
        f"train {cfg.mode}", total, progress.frames, enabled=cfg.run.progress and group.is_main
    )
    digests: list[str] = []
    t_start = time.perf_counter()
    seconds_before = progress.seconds

    def save() -> Path | None:
        return _save(run, policy, optimizer, cfg, pcfg, progress, curve)

    while progress.frames < total:
        u = progress.update
        steps_u = rollout_length(total - progress.frames, frames_per_step, t_max)
        optimizer.param_groups[0]["lr"] = actor_lr_at(u, cfg.schedule)
        generators = [
            torch.Generator().manual_seed(seed * 1_000_003 + u * 997 + i) for i in env_ids
        ]

        def cut(t: int, u: int = u, steps_u: int = steps_u) -> bool:
            # one process stops at once on a signal (a group agrees after the update)
            return (bool(stop) and not group.active) or group.should_preempt(
                u, t, steps_u, cfg.ddppo.sync_fraction, cfg.ddppo.min_rollout_fraction
            )

        t0 = time.perf_counter()
        collector.times.reset()
        policy.eval()
        transitions = collector.collect(steps_u, generators, until=cut)
        steps = len(transitions)
        episodes = [e for step in transitions for e in _finished_episodes(step.info)]
        if stop and not group.active:  # the partial rollout is dropped: the checkpoint is
            envs.close()  # the state after the last whole update
            raise Interrupted(stop.signum, save(), f"{progress.frames} frames")
        group.mark_rollout_done(u)
        rollout = collector.finish(steps)
        t1 = time.perf_counter()
        policy.train()
        stats = ppo_update(
            policy,
            optimizer,
            rollout,
            cfg.ppo,
            torch.Generator().manual_seed(seed + u),
            group if group.active else None,
            unlearned_teacher_actions=unlearned_teacher_actions(cfg.stop_owner),
            anchor_log_probs=None if anchor is None else anchor.log_probs(rollout),
        )
        collector.after_update(rollout)
        t2 = time.perf_counter()
        if cfg.run.record_digests:
            digests.append(param_digest(policy))
        teacher_steps = float(rollout.teacher.sum())
        out_of_time = 0 < cfg.run.max_minutes * 60 < time.perf_counter() - t_start
        counts = group.sum_floats(
            [float(steps * n), teacher_steps, float(len(episodes)), float(bool(stop))]
            + [float(out_of_time)]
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
            **_part_seconds(collector.times, transitions, cfg.rollout.vector == "sync"),
            "learner_seconds": t2 - t1,
            "rollout_steps": steps,
            "actor_lr": optimizer.param_groups[0]["lr"],
            "teacher_fraction": counts[1] / max(counts[0], 1.0),
            "episodes": counts[2],
            **{
                k.replace("ep_", "episode_"): (v / counts[2] if counts[2] else float("nan"))
                for k, v in zip(EPISODE_KEYS, counts[5:], strict=True)
            },
            **{k: v for k, v in stats.items() if k not in ("lr", "teacher_fraction")},
        }
        curve.append(row)
        log_row(writer, row, progress.frames)
        run.write_curve(curve)
        bar.update(progress.frames, _line(row))
        stopping = counts[3] > 0  # any process was asked to stop: all stop after this update
        timed_out = counts[4] > 0  # any process passed max_minutes: all stop after this update
        last = progress.frames >= total
        saved = None
        if progress.update % cfg.run.ckpt_every == 0 or last or stopping or timed_out:
            saved = save()
        group.barrier()
        if stopping and not last:
            envs.close()
            bar.close()
            raise Interrupted(stop.signum or signal.SIGTERM, saved, f"{progress.frames} frames")
        if timed_out and not last:
            break
    envs.close()
    bar.close()
    if cfg.run.record_digests:
        (run.path / f"digests_rank{group.rank}.json").write_text(json.dumps(digests) + "\n")
    summary = {
        "run_dir": str(run.path),
        "mode": cfg.mode,
        "stop_owner": cfg.stop_owner,
        "updates": progress.update,
        "frames": progress.frames,
        "total_frames": total,
        "finished": progress.frames >= total,
        "invocation_seconds": time.perf_counter() - t_start,
        "seconds": progress.seconds,
        "steps_per_s": progress.frames / max(progress.seconds, 1e-9),
        "world_size": group.world_size,
        "device": str(policy.device),
        "num_envs_per_process": n,
        "vector": cfg.rollout.vector,
        "final": curve[-1] if curve else {},
    }
    if writer is not None:
        writer.close()
    run.write_json("summary.json", summary)
    group.barrier()
    return summary


def _part_seconds(
    times: RolloutTimes, transitions: list[Transition], in_process: bool
) -> dict[str, float]:
    """This process's rollout seconds by part (curve.csv): `env_seconds` (wall time in
    `envs.step`), of which `sim_seconds` (ObjectNavEnv steps and resets: physics, rendering,
    metrics) and `exploit_seconds` (the guided wrapper: switch and exploit module) are summed
    over the environments (`xgx.train.timing`; in subprocesses they overlap) and, with in-process
    envs, `vector_seconds` the rest (the vector env's batching and copies); `obs_seconds`
    (numpy -> torch, `policy.prepare`, storage writes), `policy_seconds` (forward passes and
    sampling), `teacher_seconds` (reading the proposals)."""
    sim = sum(env_part_seconds(step.info, SIM_SECONDS) for step in transitions)
    worker = sum(env_part_seconds(step.info, WORKER_SECONDS) for step in transitions)
    return {
        "env_seconds": times.env_s,
        "sim_seconds": sim,
        "exploit_seconds": worker - sim,
        "vector_seconds": times.env_s - worker if in_process else float("nan"),
        "obs_seconds": times.obs_s,
        "policy_seconds": times.policy_s,
        "teacher_seconds": times.teacher_s,
    }


def _finished_episodes(info: dict[str, Any]) -> list[dict[str, float]]:
    final = info.get("final_info")
    if not final or "ep_success" not in final:
        return []
    mask = np.asarray(final.get("_ep_success", np.ones(len(final["ep_success"]), bool)))
    return [{k: float(np.asarray(final[k])[i]) for k in EPISODE_KEYS} for i in np.flatnonzero(mask)]


def _save(
    run: RunDir,
    policy: RecurrentActorCritic,
    optimizer: torch.optim.Optimizer,
    cfg: TrainConfig,
    pcfg: PolicyConfig,
    progress: Progress,
    curve: list[dict[str, float]],
) -> Path | None:
    config = asdict(cfg)
    state = checkpoint_state(
        CHECKPOINT_KIND,
        __version__,
        config,
        policy,
        optimizer,
        step=progress.update,
        frames=progress.frames,
        train_config=config,  # the key older readers (export_policy) look for
        policy_config=asdict(pcfg),
        progress=asdict(progress),
        curve=curve,
        stop_owner=cfg.stop_owner,
        embodiment=embodiment_preset(cfg.env.embodiment).to_dict(),
    )
    return run.save(state, progress.frames)


def _line(row: dict[str, float]) -> str:
    return (
        f"update {int(row['update'])} success {row['episode_success']:.3f} "
        f"spl {row['episode_spl']:.3f} ({int(row['episodes'])} eps) "
        f"teacher {row['teacher_fraction']:.3f} (env {row['env_seconds']:.1f}s, learner "
        f"{row['learner_seconds']:.1f}s)"
    )


# ------------------------------------------------------------------------------ the command


def main(argv: list[str]) -> int:
    cfg = load_config(argv)
    try:
        summary = train(cfg)
    except (CheckpointError, Interrupted) as exc:
        print(f"xgx train: {exc}", file=sys.stderr)
        return exc.exit_code if isinstance(exc, Interrupted) else 1
    if int(os.environ.get("RANK", "0")) == 0:
        sys.stdout.write(json.dumps(summary) + "\n")
    return 0
