"""PPO maths and teacher forcing: the ratio uses the executed action's old log-prob."""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from xgx.algo.ppo import PPOConfig, ppo_loss, ppo_update
from xgx.algo.storage import RolloutStorage
from xgx.policy.actor_critic import RecurrentActorCritic


class VectorEncoder(nn.Module):
    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        return obs["x"]


def tiny_policy(seed: int = 0, prev_action_dim: int = 0) -> RecurrentActorCritic:
    torch.manual_seed(seed)
    return RecurrentActorCritic(
        VectorEncoder(), 4, 3, hidden_size=8, prev_action_dim=prev_action_dim
    )


def collect(
    policy: RecurrentActorCritic, steps: int = 6, envs: int = 4, seed: int = 0
) -> RolloutStorage:
    """A synthetic rollout; env 0 is teacher-forced to action 2 on odd steps."""
    g = torch.Generator().manual_seed(seed)
    obs = {"x": torch.randn(envs, 4, generator=g)}
    st = RolloutStorage.allocate(steps, envs, obs, (policy.num_layers, policy.hidden_size))
    st.set_first(
        obs,
        policy.initial_hidden(envs),
        torch.ones(envs, dtype=torch.bool),
        torch.zeros(envs, dtype=torch.long),
    )
    for t in range(steps):
        sampled, dist, values, h = policy.act(
            {"x": st.obs["x"][t]}, st.hidden[t], st.episode_start[t], st.prev_actions[t]
        )
        teacher = torch.zeros(envs, dtype=torch.bool)
        if t % 2 == 1:
            teacher[0] = True
        executed = torch.where(teacher, torch.full_like(sampled, 2), sampled)
        done = torch.zeros(envs, dtype=torch.bool)
        done[1] = t == 2  # an episode boundary inside the rollout
        st.insert(
            actions=executed,
            logprobs=dist.log_prob(executed),
            sampled_logprobs=dist.log_prob(sampled),
            values=values,
            rewards=torch.rand(envs, generator=g),
            terminated=done,
            truncated=torch.zeros(envs, dtype=torch.bool),
            final_values=torch.zeros(envs),
            teacher=teacher,
            next_obs={"x": torch.randn(envs, 4, generator=g)},
            next_hidden=h,
        )
    return st


@pytest.mark.parametrize("prev_action_dim", [0, 3])
def test_sequence_forward_matches_step_by_step(prev_action_dim: int) -> None:
    policy = tiny_policy(prev_action_dim=prev_action_dim)
    st = collect(policy)
    logp, _, values = policy.evaluate_actions(
        {"x": st.obs["x"][:-1]},
        st.hidden[0],
        st.episode_start[:-1],
        st.prev_actions[:-1],
        st.actions,
    )
    # before any update, re-evaluation reproduces the rollout exactly: the ratio is 1
    torch.testing.assert_close(logp, st.logprobs)
    torch.testing.assert_close(values, st.values[:-1])


def test_teacher_ratio_uses_executed_action_logprob() -> None:
    policy = tiny_policy()
    st = collect(policy)
    teacher = st.teacher
    assert teacher.any()
    logp, _, _ = policy.evaluate_actions(
        {"x": st.obs["x"][:-1]},
        st.hidden[0],
        st.episode_start[:-1],
        st.prev_actions[:-1],
        st.actions,
    )
    # the stored old log-prob on teacher steps is that of the executed (teacher) action ...
    ratio_exec = (logp - st.logprobs).exp()
    assert torch.allclose(ratio_exec, torch.ones_like(ratio_exec), atol=1e-5)
    # ... and differs from the explorer's sampled one where the two actions differ
    differs = teacher & ~torch.isclose(st.sampled_logprobs, st.logprobs)
    assert differs.any()
    ratio_sampled = (logp - st.sampled_logprobs).exp()
    assert not torch.allclose(ratio_sampled[differs], torch.ones_like(ratio_sampled[differs]))


def test_ppo_loss_clipping_and_teacher_mask() -> None:
    cfg = PPOConfig(clip=0.2, value_coef=0.0, entropy_coef=0.0)
    old = torch.zeros(4)
    new = torch.log(torch.tensor([1.5, 0.5, 1.1, 1.0])).requires_grad_()
    adv = torch.tensor([1.0, -1.0, 1.0, 2.0])
    zeros = torch.zeros(4)
    mask = torch.tensor([True, True, True, False])
    loss, stats = ppo_loss(new, old, adv, zeros, zeros, zeros, zeros, mask, cfg)
    # min(r A, clip(r) A): 1.2*1 (clipped), max(-0.5,-0.8)->-0.8, 1.1; step 3 masked out
    expected = -(1.2 - 0.8 + 1.1) / 3
    assert loss.item() == pytest.approx(expected)
    assert stats["clipfrac"].item() == pytest.approx(0.5)  # steps 0 and 1 are outside [0.8, 1.2]
    loss.backward()
    assert new.grad is not None
    assert new.grad[3].item() == 0.0  # the masked teacher step gets no policy gradient
    assert new.grad[0].item() == 0.0  # clipped
    assert new.grad[2].item() == pytest.approx(-1.1 / 3)


def test_approx_kl_is_k3_estimator() -> None:
    cfg = PPOConfig()
    new = torch.log(torch.tensor([2.0]))
    z = torch.zeros(1)
    _, stats = ppo_loss(new, z, z, z, z, z, z, torch.ones(1, dtype=torch.bool), cfg)
    assert stats["approx_kl"].item() == pytest.approx((2.0 - 1.0) - math.log(2.0))


@pytest.mark.parametrize("teacher_logprob", ["executed", "sampled"])
@pytest.mark.parametrize("mask_teacher", [False, True])
def test_ppo_update_runs_and_reports_standard_stats(
    teacher_logprob: str, mask_teacher: bool
) -> None:
    policy = tiny_policy()
    st = collect(policy)
    cfg = PPOConfig(lr=1e-3, teacher_logprob=teacher_logprob, mask_teacher=mask_teacher)  # type: ignore[arg-type]
    opt = torch.optim.Adam(policy.parameters(), lr=cfg.lr)
    before = [p.detach().clone() for p in policy.parameters()]
    stats = ppo_update(policy, opt, st, cfg, generator=torch.Generator().manual_seed(0))
    for key in (
        "policy_loss",
        "value_loss",
        "entropy",
        "approx_kl",
        "clipfrac",
        "explained_variance",
        "grad_norm",
        "lr",
        "teacher_fraction",
    ):
        assert key in stats
    assert stats["teacher_fraction"] == pytest.approx(3 / 24)
    assert any(not torch.equal(a, b) for a, b in zip(before, policy.parameters(), strict=True))


def test_behaviour_logprob_makes_teacher_ratio_the_policy_probability() -> None:
    """With teacher_logprob='behaviour' the stored denominator on teacher steps is the exploit
    module's probability (1), so the ratio equals pi_theta(executed)."""
    policy = tiny_policy()
    st = collect(policy)
    cfg = PPOConfig(teacher_logprob="behaviour", epochs=1, num_minibatches=1, lr=0.0)
    opt = torch.optim.SGD(policy.parameters(), lr=0.0)
    stats = ppo_update(policy, opt, st, cfg)
    logp, _, _ = policy.evaluate_actions(
        {"x": st.obs["x"][:-1]},
        st.hidden[0],
        st.episode_start[:-1],
        st.prev_actions[:-1],
        st.actions,
    )
    ratio = logp[st.teacher].exp()
    assert (ratio < 1).all()
    # k3 of ratio r against denominator 1: (r - 1) - log r, averaged over teacher steps
    expected = ((ratio - 1) - ratio.log()).mean().item()
    assert stats["teacher_approx_kl"] == pytest.approx(expected, rel=1e-5)
    assert stats["explore_approx_kl"] == pytest.approx(0.0, abs=1e-6)  # lr 0: explorer unchanged
