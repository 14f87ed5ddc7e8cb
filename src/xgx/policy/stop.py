"""Who may call STOP: one named choice through imitation, RL and inference (issue 21).

- `explorer` (the paper): the explorer's head has STOP; the exploit module's STOP steps, in the
  demonstrations and teacher-forced in RL rollouts, train it like any other action.
- `no_teacher_stop`: the explorer may STOP, but the teacher's STOP steps (the expert's exploit
  module in the demonstrations, the exploit module in RL) are masked out of the policy loss;
  in RL they stay in the value loss and in GAE.
- `exploit`: the explorer's head has no STOP: its logit is -inf, so its probability is exactly 0
  in behaviour cloning, in RL rollouts and updates, and at inference; only the exploit module
  stops. Teacher STOP steps are masked out of the policy loss (their log-probability is -inf),
  and behaviour cloning has no STOP targets.

Every IL and RL checkpoint records its `stop_owner` (absent: `explorer`, how every checkpoint
before this was trained). Running a checkpoint under another ownership is an error
(`check_stop_owner`) unless the user asks for the conversion, which only changes whether the
STOP logit is masked (`explorer`/`no_teacher_stop` -> `exploit` is the old `explorer_stop=false`
of `--agent policy`).
"""

from __future__ import annotations

from typing import Any, Literal, get_args

import numpy as np

from xgx.task.spec import STOP
from xgx.utils.checkpoint import CheckpointError

StopOwner = Literal["explorer", "no_teacher_stop", "exploit"]
STOP_OWNERS: tuple[str, ...] = get_args(StopOwner)
LEGACY_STOP_OWNER: StopOwner = "explorer"
"""the ownership of checkpoints that do not record one"""


class StopOwnerError(CheckpointError):
    """A checkpoint run under a STOP ownership it was not trained with (the commands print
    checkpoint errors in one line)."""


def check_owner_name(owner: str) -> StopOwner:
    if owner not in STOP_OWNERS:
        raise ValueError(f"stop_owner must be one of {', '.join(STOP_OWNERS)}, not {owner!r}")
    return owner  # type: ignore[return-value]


def explorer_may_stop(owner: str) -> bool:
    """False where STOP is masked out of the explorer's head (`exploit`)."""
    return check_owner_name(owner) != "exploit"


def forbidden_actions(owner: str) -> tuple[int, ...]:
    """The action ids whose logit the explorer's head sets to -inf under `owner`."""
    return () if explorer_may_stop(owner) else (STOP,)


def unlearned_teacher_actions(owner: str) -> tuple[int, ...]:
    """Teacher steps executing one of these actions leave the policy loss (`ppo_update`)."""
    return () if check_owner_name(owner) == "explorer" else (STOP,)


def owner_of(state: dict[str, Any]) -> StopOwner:
    """The `stop_owner` a checkpoint records (`LEGACY_STOP_OWNER` where it records none)."""
    return check_owner_name(str(state.get("stop_owner", LEGACY_STOP_OWNER)))


def check_stop_owner(trained: str, wanted: str, convert: bool, what: str) -> StopOwner:
    """The ownership to run `what` (a checkpoint path) under: `wanted`; `StopOwnerError` in one
    line if it differs from `trained` and `convert` is False. The conversion masks or unmasks
    the STOP logit; nothing else about the checkpoint changes."""
    trained, wanted = check_owner_name(trained), check_owner_name(wanted)
    if trained != wanted and not convert:
        raise StopOwnerError(
            f"{what} was trained with stop_owner={trained}, not {wanted}: run it with "
            f"stop_owner={trained}, or ask for the conversion (convert_stop=true)"
        )
    return wanted


def bc_step_mask(
    owner: str,
    actions: np.ndarray,
    teacher: np.ndarray | None,
    exploit_steps: Literal["keep", "drop"] = "drop",
) -> np.ndarray:
    """bool (S,): the demonstration steps whose expert action is a behaviour-cloning target.

    `teacher` (bool (S,)) marks the expert's exploit-module steps (`xgx demos`); `explorer`
    keeps every step; `no_teacher_stop` drops the teacher's STOP steps; `exploit` drops every
    STOP target and, with `exploit_steps='drop'`, every teacher step. The dropped steps stay in
    the sequences (the GRU sees them, as it does at inference) with weight 0."""
    owner = check_owner_name(owner)
    actions = np.asarray(actions)
    needs_teacher = owner == "no_teacher_stop" or (owner == "exploit" and exploit_steps == "drop")
    if needs_teacher and teacher is None:
        raise ValueError(
            f"stop_owner={owner} (exploit_steps={exploit_steps}) needs the demonstrations' "
            "teacher flags: record them again with this version of `xgx demos`"
        )
    keep = np.ones(actions.shape, bool)
    if owner == "no_teacher_stop":
        assert teacher is not None
        keep &= ~(np.asarray(teacher, bool) & (actions == STOP))
    elif owner == "exploit":
        keep &= actions != STOP
        if exploit_steps == "drop":
            assert teacher is not None
            keep &= ~np.asarray(teacher, bool)
    return keep
