"""STOP ownership (`xgx.policy.stop`, issue 21): under `exploit` the explorer's STOP probability
is exactly 0 in behaviour cloning, RL and inference; BC under `exploit` has no STOP target;
teacher STOP steps leave the PPO policy loss (hand-computed); a checkpoint run under another
ownership is a one-line error unless converted."""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from xgx.agents.policy_agent import PolicyExplorer, load_policy
from xgx.algo.imitation import bc_loss
from xgx.algo.ppo import PPOConfig, ppo_loss, ppo_update
from xgx.algo.storage import RolloutStorage
from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.policy.stop import (
    StopOwnerError,
    bc_step_mask,
    forbidden_actions,
    unlearned_teacher_actions,
)
from xgx.task.spec import MOVE_FORWARD, STOP, TURN_LEFT


class VectorEncoder(nn.Module):
    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        return obs["x"]


def tiny_policy(forbid: tuple[int, ...] = ()) -> RecurrentActorCritic:
    torch.manual_seed(0)
    policy = RecurrentActorCritic(VectorEncoder(), 4, 6, hidden_size=8, prev_action_dim=4)
    with torch.no_grad():
        policy.actor.bias[STOP] = 20.0  # STOP is by far the likeliest action where allowed
    policy.forbid_actions(forbid)
    return policy


def test_bc_targets_per_owner() -> None:
    actions = np.array([MOVE_FORWARD, TURN_LEFT, STOP, MOVE_FORWARD, STOP])
    teacher = np.array([False, True, True, False, False])  # step 4: the explorer's own STOP
    assert bc_step_mask("explorer", actions, teacher).all()
    assert bc_step_mask("no_teacher_stop", actions, teacher).tolist() == [1, 1, 0, 1, 1]
    assert bc_step_mask("exploit", actions, None, "keep").tolist() == [1, 1, 0, 1, 0]
    assert bc_step_mask("exploit", actions, teacher, "drop").tolist() == [1, 0, 0, 1, 0]
    assert bc_step_mask("exploit", actions, teacher).tolist() == [1, 0, 0, 1, 0]  # drop: default
    with pytest.raises(ValueError, match="teacher flags"):
        bc_step_mask("no_teacher_stop", actions, None)
    with pytest.raises(ValueError, match="teacher flags"):
        bc_step_mask("exploit", actions, None)
    with pytest.raises(ValueError, match="stop_owner must be one of"):
        bc_step_mask("nobody", actions, teacher)


def test_forbidden_stop_has_probability_zero_and_bc_loss_stays_finite() -> None:
    policy = tiny_policy(forbidden_actions("exploit"))
    T, N = 5, 2
    obs = {"x": torch.randn(T, N, 4)}
    start = torch.zeros(T, N, dtype=torch.bool)
    start[0] = True
    prev = torch.zeros(T, N, dtype=torch.long)
    logits, _, _ = policy.forward_sequence(obs, policy.initial_hidden(N), start, prev)
    assert torch.equal(torch.softmax(logits, -1)[..., STOP], torch.zeros(T, N))
    # a STOP target in the batch (weight 0 under `exploit`): the loss is the others' alone
    actions = torch.full((T, N), MOVE_FORWARD)
    actions[2, 1] = STOP
    weights = torch.ones(T, N)
    weights[2, 1] = 0.0
    loss, _ = bc_loss(logits, actions, weights)
    ce = -torch.log_softmax(logits, -1)[..., MOVE_FORWARD]
    keep = weights > 0
    assert loss.item() == pytest.approx(ce[keep].mean().item(), rel=1e-6)
    loss.backward()
    assert all(torch.isfinite(p.grad).all() for p in policy.parameters() if p.grad is not None)


def test_masked_teacher_stop_policy_loss_by_hand() -> None:
    """Four steps, the last a teacher STOP under `exploit`: log-probability -inf under both
    policies, outside the policy mask; the loss is the clipped surrogate of the other three."""
    cfg = PPOConfig(clip=0.2, value_coef=0.0, entropy_coef=0.0)
    old = torch.tensor([0.0, 0.0, 0.0, -math.inf])
    new = torch.tensor([math.log(1.5), math.log(0.5), math.log(1.1), -math.inf]).requires_grad_()
    adv = torch.tensor([1.0, -1.0, 1.0, 5.0])
    z = torch.zeros(4)
    mask = torch.tensor([True, True, True, False])
    loss, stats = ppo_loss(new, old, adv, z, z, z, z, mask, cfg)
    # min(r A, clip(r) A): 1.2 (clipped), -0.8, 1.1; the STOP step adds nothing
    assert loss.item() == pytest.approx(-(1.2 - 0.8 + 1.1) / 3)
    assert math.isfinite(stats["approx_kl"].item())
    loss.backward()
    assert new.grad is not None and torch.isfinite(new.grad).all()
    assert new.grad[3].item() == 0.0 and new.grad[2].item() == pytest.approx(-1.1 / 3)


def _rollout(policy: RecurrentActorCritic, teacher_action: int) -> RolloutStorage:
    """Six steps of four envs; env 0 is teacher-forced to `teacher_action` on odd steps."""
    g = torch.Generator().manual_seed(0)
    envs = 4
    obs = {"x": torch.randn(envs, 4, generator=g)}
    st = RolloutStorage.allocate(6, envs, obs, (policy.num_layers, policy.hidden_size))
    st.set_first(obs, policy.initial_hidden(envs), torch.ones(envs, dtype=torch.bool),
                 torch.zeros(envs, dtype=torch.long))  # fmt: skip
    for t in range(6):
        sampled, dist, values, h = policy.act(
            {"x": st.obs["x"][t]}, st.hidden[t], st.episode_start[t], st.prev_actions[t]
        )
        assert policy.forbidden_actions == () or not (sampled == STOP).any()
        teacher = torch.zeros(envs, dtype=torch.bool)
        teacher[0] = t % 2 == 1
        executed = torch.where(teacher, torch.full_like(sampled, teacher_action), sampled)
        st.insert(actions=executed, logprobs=dist.log_prob(executed),
                  sampled_logprobs=dist.log_prob(sampled), values=values,
                  rewards=torch.rand(envs, generator=g), terminated=torch.zeros(envs, dtype=torch.bool),
                  truncated=torch.zeros(envs, dtype=torch.bool), final_values=torch.zeros(envs),
                  teacher=teacher, next_obs={"x": torch.randn(envs, 4, generator=g)},
                  next_hidden=h)  # fmt: skip
    return st


def test_rl_under_exploit_never_samples_stop_and_masks_teacher_stops() -> None:
    policy = tiny_policy(forbidden_actions("exploit"))
    st = _rollout(policy, teacher_action=STOP)
    assert torch.isinf(st.logprobs[st.teacher]).all()  # the teacher's STOP: probability 0
    cfg = PPOConfig(lr=1e-3)
    opt = torch.optim.Adam(policy.parameters(), lr=cfg.lr)
    with pytest.raises(ValueError, match="log-probability -inf"):
        ppo_update(policy, opt, st, cfg, torch.Generator().manual_seed(0))
    stats = ppo_update(policy, opt, st, cfg, torch.Generator().manual_seed(0),
                       unlearned_teacher_actions=unlearned_teacher_actions("exploit"))  # fmt: skip
    assert stats["policy_fraction"] == pytest.approx(21 / 24)
    assert all(torch.isfinite(p).all() for p in policy.parameters())
    logp, _, _ = policy.evaluate_actions(
        {"x": st.obs["x"][:-1]}, st.hidden[0], st.episode_start[:-1], st.prev_actions[:-1],
        torch.full_like(st.actions, STOP),
    )  # fmt: skip
    assert torch.isinf(logp).all()  # still exactly 0 after the update


def test_no_teacher_stop_masks_only_teacher_stops() -> None:
    policy = tiny_policy()
    st = _rollout(policy, teacher_action=STOP)
    cfg = PPOConfig(lr=1e-3)
    opt = torch.optim.Adam(policy.parameters(), lr=cfg.lr)
    stats = ppo_update(policy, opt, st, cfg, torch.Generator().manual_seed(0),
                       unlearned_teacher_actions=unlearned_teacher_actions("no_teacher_stop"))  # fmt: skip
    assert stats["policy_fraction"] == pytest.approx(21 / 24)
    assert unlearned_teacher_actions("explorer") == ()


def _checkpoint(tmp_path: Path, owner: str | None) -> Path:
    pcfg = PolicyConfig(image_hw=(32, 32), hidden_size=16)
    torch.manual_seed(0)
    policy = build_objectnav_policy(pcfg)
    with torch.no_grad():
        policy.actor.bias[STOP] = 50.0
    state = {"model": policy.state_dict(), "policy_config": asdict(pcfg)}
    if owner is not None:
        state["stop_owner"] = owner
    path = tmp_path / f"{owner}.pt"
    torch.save(state, path)
    return path


OBS = {
    "rgb": np.zeros((32, 32, 3), np.uint8),
    "depth": np.ones((32, 32, 1), np.float32),
    "objectgoal": np.array([1]),
    "gps": np.zeros(2, np.float32),
    "compass": np.zeros(1, np.float32),
}


def test_inference_follows_the_checkpoint_and_mismatches_are_one_line_errors(
    tmp_path: Path,
) -> None:
    exploit = _checkpoint(tmp_path, "exploit")
    policy, _ = load_policy(exploit)
    explorer = PolicyExplorer(policy, seed=0)
    assert all(explorer.act(OBS) != STOP for _ in range(10))
    assert explorer.last_probs is not None and explorer.last_probs[STOP] == 0.0
    with pytest.raises(StopOwnerError) as err:
        load_policy(exploit, stop_owner="explorer")
    assert len(str(err.value).splitlines()) == 1 and "stop_owner=exploit" in str(err.value)
    unmasked, _ = load_policy(exploit, stop_owner="explorer", convert_stop=True)
    assert unmasked.forbidden_actions == ()
    legacy = _checkpoint(tmp_path, None)  # older checkpoints: trained with `explorer`
    assert load_policy(legacy)[0].forbidden_actions == ()
    assert PolicyExplorer(load_policy(legacy)[0], seed=0).act(OBS) == STOP  # STOP almost surely
    with pytest.raises(StopOwnerError, match="stop_owner=explorer, not exploit"):
        load_policy(legacy, stop_owner="exploit")
    converted, _ = load_policy(legacy, stop_owner="exploit", convert_stop=True)
    assert converted.forbidden_actions == (STOP,)
