"""Where an `xgx train` run starts: a new policy (the IL checkpoint's or a fresh preset), or a
checkpoint to resume, read and checked against the config (`FIXED_ON_RESUME`, by name) before
anything in the run folder is rewritten; under torchrun every process agrees on the outcome."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

from torch import nn

from xgx.algo.distributed import Distributed
from xgx.exploit.module import legacy_rules_record
from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.objectnav_net import PRESETS, PolicyConfig, build_objectnav_policy
from xgx.policy.stop import forbidden_actions
from xgx.train.il_config import CHECKPOINT_KIND as IL_CHECKPOINT_KIND
from xgx.train.rl_config import CHECKPOINT_KIND, FIXED_ON_RESUME, TrainConfig
from xgx.utils.checkpoint import CheckpointError, fixed_on_resume, read_checkpoint
from xgx.utils.runs import RunDir, RunDirError

REQUIRED_KEYS = frozenset({"kind", "model", "optimizer", "progress", "train_config"})


def load_start(cfg: TrainConfig) -> tuple[RecurrentActorCritic, PolicyConfig]:
    """The policy a new run starts from: the IL checkpoint's, or a fresh preset one, with the
    run's STOP ownership (an IL checkpoint trained with another one needs `convert_stop`)."""
    from xgx.agents.policy_agent import load_policy

    if cfg.start.il_checkpoint is None:
        pcfg = PRESETS[cfg.start.preset]()
        policy = build_objectnav_policy(pcfg)
    else:
        policy, pcfg = load_policy(
            cfg.start.il_checkpoint, stop_owner=cfg.stop_owner, convert_stop=cfg.start.convert_stop
        )
    if zero_critic(cfg):
        nn.init.zeros_(policy.critic.weight)
        nn.init.zeros_(policy.critic.bias)
    policy.forbid_actions(forbidden_actions(cfg.stop_owner))
    return policy, pcfg


def zero_critic(cfg: TrainConfig) -> bool:
    """Whether a new run zeroes the critic head (`StartConfig.critic_init`)."""
    if cfg.start.critic_init != "auto":
        return cfg.start.critic_init == "zero"
    if cfg.start.il_checkpoint is None:
        return False  # a fresh policy keeps its orthogonal initialisation
    kind = read_checkpoint(Path(cfg.start.il_checkpoint), required={"kind"})["kind"]
    return bool(kind == IL_CHECKPOINT_KIND)


def check_resumable(state: dict[str, Any], cfg: TrainConfig, path: Path) -> None:
    """`CheckpointError` naming what makes `state` (read from `path`) unfit for this run."""
    if state["kind"] != CHECKPOINT_KIND:
        raise CheckpointError(f"{path} is a {state['kind']!r} checkpoint, not {CHECKPOINT_KIND!r}")
    saved = legacy_rules_record(state["train_config"])
    mode = saved.get("mode")
    if mode != cfg.mode:
        raise CheckpointError(f"{path} was trained with --mode {mode}, not {cfg.mode}")
    fixed_on_resume(saved, asdict(cfg), FIXED_ON_RESUME, str(path))
    if cfg.start.il_checkpoint is None and "policy_config" in state:
        fixed_on_resume(
            state["policy_config"],
            asdict(PRESETS[cfg.start.preset]()),
            list(state["policy_config"]),
            f"{path} (the policy of --preset {cfg.start.preset})",
        )


@dataclass
class Progress:
    update: int = 0
    frames: int = 0
    seconds: float = 0.0


T = TypeVar("T")


def on_every_rank(group: Distributed, fn: Callable[[], T]) -> T:
    """`fn()` on every process; if it fails on any, it fails on all (each with its own message,
    or one naming the other process), so that no process waits for the others at a collective."""
    error: BaseException | None = None
    try:
        out = fn()
    except (ValueError, RuntimeError) as exc:
        error = exc
    failed = group.sum_floats([float(error is not None)])[0]
    if error is not None:
        raise error
    if failed:
        raise RunDirError("another process of the group could not start the run (see its message)")
    return out


def open_run(
    cfg: TrainConfig, group: Distributed
) -> tuple[RunDir, RecurrentActorCritic, PolicyConfig, dict[str, Any] | None]:
    """Claim the run folder (process 0), read and check the checkpoint to resume from, and build
    the policy; nothing in the folder is rewritten yet."""
    run = RunDir.open(cfg.run.run_dir, cfg.run.resume, cfg.run.overwrite, owner=group.is_main)
    try:
        path = run.resume_checkpoint()
        if path is None:
            if cfg.run.resume and group.is_main:
                print(f"xgx train: no checkpoint in {run.path} yet: starting", file=sys.stderr)
            policy, pcfg = load_start(cfg)
            return run, policy, pcfg, None
        state = run.load_resume(REQUIRED_KEYS)
        check_resumable(state, cfg, path)
        from xgx.agents.policy_agent import policy_config_from_dict

        pcfg = policy_config_from_dict(state["policy_config"])
        policy = build_objectnav_policy(pcfg)
        policy.forbid_actions(forbidden_actions(cfg.stop_owner))
        return run, policy, pcfg, state
    except BaseException:
        run.close()
        raise
