"""GAE against hand-computed values, with terminated and truncated episode ends."""

from __future__ import annotations

import pytest
import torch

from xgx.algo.gae import compute_gae


def test_gae_hand_computed_single_env() -> None:
    # T=3, one env. Step 0 normal, step 1 truncated (bootstrap with the final obs value 0.5),
    # step 2 terminated.
    gamma, lam = 0.9, 0.8
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    values = torch.tensor([[0.1], [0.2], [0.3], [0.4]])
    terminated = torch.tensor([[False], [False], [True]])
    truncated = torch.tensor([[False], [True], [False]])
    final_values = torch.tensor([[0.0], [0.5], [0.0]])
    adv, ret = compute_gae(rewards, values, terminated, truncated, final_values, gamma, lam)
    d2 = 3.0 - 0.3  # terminal: no bootstrap
    d1 = 2.0 + gamma * 0.5 - 0.2  # truncated: bootstrap from the final observation, not values[2]
    d0 = 1.0 + gamma * 0.2 - 0.1
    a2, a1 = d2, d1  # the recursion stops at both boundaries
    a0 = d0 + gamma * lam * a1
    assert adv[:, 0].tolist() == pytest.approx([a0, a1, a2])
    assert ret[:, 0].tolist() == pytest.approx([a0 + 0.1, a1 + 0.2, a2 + 0.3])


def test_gae_bootstraps_last_value_and_is_per_env() -> None:
    gamma, lam = 0.99, 0.95
    rewards = torch.zeros(2, 2)
    rewards[1, 1] = 1.0
    values = torch.tensor([[0.0, 0.0], [0.0, 0.0], [2.0, 5.0]])
    flags = torch.zeros(2, 2, dtype=torch.bool)
    adv, _ = compute_gae(rewards, values, flags, flags, torch.zeros(2, 2), gamma, lam)
    # env 0: only the bootstrap value at T matters
    assert adv[1, 0].item() == pytest.approx(gamma * 2.0)
    assert adv[0, 0].item() == pytest.approx(gamma * lam * gamma * 2.0)
    # env 1: reward then bootstrap
    assert adv[1, 1].item() == pytest.approx(1.0 + gamma * 5.0)


def test_truncation_that_also_terminates_counts_as_termination() -> None:
    rewards = torch.tensor([[1.0]])
    values = torch.tensor([[0.0], [9.0]])
    both = torch.tensor([[True]])
    adv, _ = compute_gae(rewards, values, both, both, torch.tensor([[7.0]]), 0.99, 0.95)
    assert adv.item() == pytest.approx(1.0)
