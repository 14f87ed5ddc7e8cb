"""Generalised Advantage Estimation over a rollout with Gymnasium's two kinds of episode end.

Axes: time first, then environments: rewards (T, N), values (T + 1, N).

`terminated[t]` means the transition t -> t+1 ended the episode in a terminal state (STOP, goal
reached, lava): the value beyond it is zero. `truncated[t]` means the episode was cut by the time
limit: the state after it is not terminal, so the return is bootstrapped with the critic's value
of the *final* observation of that episode, `final_values[t]` (the vector env has already reset,
so `values[t + 1]` belongs to the next episode). In both cases the advantage recursion stops at
the boundary. This is the correct treatment; treating truncation as termination (what many
codebases, and the authors' Habitat code, do) biases values down near the step limit.
"""

from __future__ import annotations

import torch


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    final_values: torch.Tensor,
    gamma: float,
    gae_lambda: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns, both (T, N).

    Args:
        rewards: (T, N) reward of transition t.
        values: (T + 1, N) critic values of the observations, the last one the bootstrap value.
        terminated: (T, N) bool, transition t reached a terminal state.
        truncated: (T, N) bool, transition t hit the time limit (and did not terminate).
        final_values: (T, N) critic value of the final observation where `truncated`, else ignored.
        gamma: discount.
        gae_lambda: GAE lambda (the paper's tau).
    """
    steps = rewards.shape[0]
    terminated = terminated.to(rewards.dtype)
    truncated = truncated.to(rewards.dtype) * (1.0 - terminated)
    ended = torch.clamp(terminated + truncated, max=1.0)
    # value of the state after transition t, as seen from the episode that made transition t
    next_values = values[1:] * (1.0 - ended) + final_values * truncated
    deltas = rewards + gamma * next_values - values[:-1]
    advantages = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in reversed(range(steps)):
        running = deltas[t] + gamma * gae_lambda * (1.0 - ended[t]) * running
        advantages[t] = running
    return advantages, advantages + values[:-1]
