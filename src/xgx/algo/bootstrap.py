"""Bootstrapping at truncation with auto-resetting vector envs (Gymnasium's SAME_STEP mode).

When an episode is truncated, the observation returned for that env is already the next
episode's first; the final one is in `info["final_obs"]`. GAE needs the critic's value of that
final observation (`RolloutStorage.final_values`), computed with the GRU state after the step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from xgx.policy.actor_critic import RecurrentActorCritic


def final_values(
    policy: RecurrentActorCritic,
    info: dict[str, Any],
    truncated: np.ndarray,
    hidden: torch.Tensor,
    executed: torch.Tensor,
    keys: Sequence[str] | None = None,
) -> torch.Tensor:
    """Critic value of the final observation of each truncated episode (0 elsewhere), on the
    device of `hidden`; `keys` selects the policy's observation keys (default: all of the final
    observation's)."""
    values = torch.zeros(len(truncated), device=hidden.device)
    idx = np.flatnonzero(truncated)
    if len(idx) == 0:
        return values
    final = info["final_obs"]
    names = list(keys) if keys is not None else list(final[idx[0]])
    obs = {
        k: torch.as_tensor(np.stack([final[i][k] for i in idx])).to(hidden.device) for k in names
    }
    with torch.no_grad():
        _, v, _ = policy.forward_step(
            obs, hidden[idx], torch.zeros(len(idx), dtype=torch.bool), executed[idx]
        )
    values[idx] = v
    return values
