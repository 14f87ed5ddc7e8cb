"""The shared rollout loop (`xgx.algo.rollout`) against a hand-made vector env: teacher steps
executed and flagged, both old log-probs, same-step resets, the truncation bootstrap, a cut
rollout, and the sampling streams."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn
from torch.distributions import Categorical

from xgx.algo.rollout import Collector, Proposal, sample_actions
from xgx.policy.actor_critic import RecurrentActorCritic

TEACHER_ACTION = 2


class VectorEncoder(nn.Module):
    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        return obs["x"]


def tiny_policy() -> RecurrentActorCritic:
    torch.manual_seed(0)
    return RecurrentActorCritic(VectorEncoder(), 4, 3, hidden_size=8, prev_action_dim=3)


class ScriptedEnvs:
    """N environments whose episodes last `lengths[i]` steps and end by `ends[i]`: 'terminated',
    'truncated' or 'both' (Gymnasium's SAME_STEP autoreset: the observation returned at an end
    is the next episode's first, the final one is in `info["final_obs"]`). Observation `x` =
    (env, episode, step in episode, 1); the reward is the step; actions received are kept."""

    def __init__(self, lengths: list[int], ends: list[str]) -> None:
        self.lengths, self.ends = lengths, ends
        self.episode = [0] * len(lengths)
        self.t = [0] * len(lengths)
        self.received: list[np.ndarray] = []

    def _obs(self, i: int) -> dict[str, np.ndarray]:
        return {"x": np.array([i, self.episode[i], self.t[i], 1.0], dtype=np.float32)}

    def _batch(self) -> dict[str, np.ndarray]:
        return {"x": np.stack([self._obs(i)["x"] for i in range(len(self.t))])}

    def reset(self) -> dict[str, np.ndarray]:
        return self._batch()

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict]:  # type: ignore[type-arg]
        self.received.append(np.array(actions))
        n = len(self.t)
        reward = np.array(self.t, dtype=np.float64)
        terminated, truncated = np.zeros(n, bool), np.zeros(n, bool)
        final = np.full(n, None, dtype=object)
        for i in range(n):
            self.t[i] += 1
            if self.t[i] == self.lengths[i]:
                terminated[i] = self.ends[i] in ("terminated", "both")
                truncated[i] = self.ends[i] in ("truncated", "both")
                final[i] = self._obs(i)
                self.episode[i] += 1
                self.t[i] = 0
        done = terminated | truncated
        info = {"final_obs": final, "_final_obs": done} if done.any() else {}
        return self._batch(), reward, terminated, truncated, info


def odd_step_teacher(obs: dict[str, np.ndarray]) -> Proposal:
    """Acts (action 2) on the odd steps of every episode."""
    mask = torch.as_tensor(obs["x"][:, 2] % 2 == 1)
    return Proposal(torch.full((len(mask),), TEACHER_ACTION), mask)


def generators(n: int, seed: int = 7) -> list[torch.Generator]:
    return [torch.Generator().manual_seed(seed + i) for i in range(n)]


def test_teacher_steps_are_executed_flagged_and_stored_with_both_old_logprobs() -> None:
    envs = ScriptedEnvs([5, 5, 5], ["terminated"] * 3)
    policy = tiny_policy()
    collector = Collector.start(envs, envs.reset(), policy, 6, teacher=odd_step_teacher)
    steps = collector.collect(6, generators(3))
    st = collector.storage
    assert len(steps) == 6
    # the env received what was stored, and the teacher's action wherever it proposed one
    assert torch.equal(torch.as_tensor(np.stack(envs.received)), st.actions)
    expected_teacher = st.obs["x"][:-1, :, 2] % 2 == 1
    assert torch.equal(st.teacher, expected_teacher) and st.teacher.any()
    assert (st.actions[st.teacher] == TEACHER_ACTION).all()
    # replay the explorer: the same logits, the same samples from the same generators
    gens = generators(3)
    sampled = []
    for t in range(6):
        with torch.no_grad():
            logits, _, _ = policy.forward_step(
                {"x": st.obs["x"][t]}, st.hidden[t], st.episode_start[t], st.prev_actions[t]
            )
        dist = Categorical(logits=logits)
        sampled.append(sample_actions(dist, gens))
        torch.testing.assert_close(st.logprobs[t], dist.log_prob(st.actions[t]))
        torch.testing.assert_close(st.sampled_logprobs[t], dist.log_prob(sampled[-1]))
    sampled_t = torch.stack(sampled)
    explore = ~st.teacher
    assert torch.equal(st.actions[explore], sampled_t[explore])  # the sample is executed there
    assert torch.equal(st.logprobs[explore], st.sampled_logprobs[explore])
    overridden = st.teacher & (sampled_t != TEACHER_ACTION)
    assert overridden.any()  # teacher steps whose sample was another action: two log-probs
    assert (st.logprobs[overridden] != st.sampled_logprobs[overridden]).all()
    # the GRU's previous action is the executed one, teacher steps included
    assert torch.equal(st.prev_actions[1:], st.actions)


def test_plain_ppo_has_no_teacher_step() -> None:
    envs = ScriptedEnvs([5, 5], ["terminated"] * 2)
    collector = Collector.start(envs, envs.reset(), tiny_policy(), 6)
    collector.collect(6)
    st = collector.storage
    assert not st.teacher.any()
    assert torch.equal(st.logprobs, st.sampled_logprobs)


def test_same_step_resets_and_the_truncation_bootstrap_value() -> None:
    # env 0 terminates after 3 steps, env 1 is truncated after 2, env 2 ends both ways after 4
    envs = ScriptedEnvs([3, 2, 4], ["terminated", "truncated", "both"])
    policy = tiny_policy()
    collector = Collector.start(envs, envs.reset(), policy, 5)
    steps = collector.collect(5, generators(3))
    st = collector.storage
    assert st.terminated[:, 0].tolist() == [False, False, True, False, False]
    assert st.truncated[:, 1].tolist() == [False, True, False, True, False]
    assert not st.terminated[:, 1].any()
    # terminated and truncated at once is a termination: nothing to bootstrap
    assert st.terminated[3, 2] and not st.truncated[3, 2] and not steps[3].truncated[2]
    ended = st.terminated | st.truncated
    assert torch.equal(st.episode_start[1:], ended)
    # the observation after an end is the next episode's first (same-step reset)
    for t, i in ended.nonzero().tolist():
        assert st.obs["x"][t + 1, i, 1] == st.obs["x"][t, i, 1] + 1  # episode counter
        assert st.obs["x"][t + 1, i, 2] == 0  # its first step
    # the critic's value of env 1's final observation, with the GRU state after the step
    for t in (1, 3):
        final = torch.tensor([[1.0, (t - 1) / 2, 2.0, 1.0]])
        with torch.no_grad():
            _, value, _ = policy.forward_step(
                {"x": final},
                st.hidden[t + 1, 1:2],
                torch.zeros(1, dtype=torch.bool),
                st.actions[t, 1:2],
            )
        torch.testing.assert_close(st.final_values[t, 1], value[0])
    assert (st.final_values[~st.truncated] == 0).all()


def test_a_cut_rollout_is_bootstrapped_where_it_stops_and_continues_from_there() -> None:
    envs = ScriptedEnvs([9, 9], ["terminated"] * 2)
    policy = tiny_policy()
    collector = Collector.start(envs, envs.reset(), policy, 6, teacher=odd_step_teacher)
    steps = collector.collect(6, until=lambda t: t == 4)  # preempted before step 4
    assert len(steps) == 4 and len(envs.received) == 4
    batch = collector.finish(len(steps))
    assert batch.num_steps == 4
    st = collector.storage
    with torch.no_grad():
        _, value, _ = policy.forward_step(
            {"x": st.obs["x"][4]}, st.hidden[4], st.episode_start[4], st.prev_actions[4]
        )
    torch.testing.assert_close(batch.values[-1], value)
    assert torch.equal(st.values[4], value)  # the prefix is a view of the storage
    last = st.obs["x"][4].clone()
    collector.after_update(batch)
    assert st.step == 0 and torch.equal(st.obs["x"][0], last)
    collector.collect(2)
    assert st.obs["x"][2, :, 2].tolist() == [6.0, 6.0]  # the episodes went on


def test_sample_actions_streams() -> None:
    dist = Categorical(logits=torch.randn(5, 4, generator=torch.Generator().manual_seed(3)))
    torch.manual_seed(11)
    expected = dist.sample()
    torch.manual_seed(11)
    assert torch.equal(sample_actions(dist), expected)  # torch's stream: Categorical.sample
    # one generator per environment: an environment's samples do not depend on the others
    batch = sample_actions(dist, generators(5, seed=1))  # env 2 draws from seed 3
    alone = sample_actions(Categorical(logits=dist.logits[2:3]), generators(1, seed=3))
    assert batch[2] == alone[0]


@pytest.mark.parametrize("ends", ["terminated", "truncated"])
def test_transitions_report_the_episode_ends(ends: str) -> None:
    envs = ScriptedEnvs([2], [ends])
    collector = Collector.start(envs, envs.reset(), tiny_policy(), 4)
    steps = collector.collect(4)
    done = [bool(s.terminated[0] or s.truncated[0]) for s in steps]
    assert done == [False, True, False, True]
    assert [float(s.reward[0]) for s in steps] == [0.0, 1.0, 0.0, 1.0]
    assert collector.times.env_s > 0 and collector.times.policy_s > 0
