"""The rollout loop of every trainer (MiniGrid and ObjectNav): teacher forcing in one place.

XGX (DESIGN section 6): in exploit states the exploit module's action is executed and stored,
and PPO learns from the mixed trajectory. `Collector` holds what lasts between updates: the
vector env, its latest observation (numpy, as the env returned it: the teacher reads it) and the
`RolloutStorage`, whose index 0 is the next rollout's first step. `collect` runs the steps; per
step, for the N environments at once:

1. one forward pass of the policy on the stored observations of all N environments: logits,
   values, the next GRU state;
2. the explorer's action, sampled from Categorical(logits) on the CPU (`sample_actions`: one
   generator per environment, or torch's global stream);
3. the teacher's `Proposal` for the current observation, a boolean mask and its actions: where
   the mask is set the teacher's action is executed (a teacher step), elsewhere the sample;
4. `envs.step(executed)`, auto-resetting in the same step (Gymnasium's SAME_STEP mode): where an
   episode ended, the observation returned is already the next episode's first and the final
   one is in `info["final_obs"]`;
5. stored: the executed action, log pi_old of the executed and of the sampled action (the
   Categorical log-probabilities the learner's `evaluate_actions` computes: `PPOConfig.
   teacher_logprob` picks one on teacher steps), the value, the reward, `terminated`,
   `truncated` (only where not terminated), the critic's value of the final observation where
   truncated (`xgx.algo.bootstrap`, for GAE), the teacher flag, the next observation (prepared
   once by `policy.prepare`, so the learner does not redo it every epoch) and GRU state. The
   next step's `episode_start` is terminated | truncated and its previous action is the executed
   one: the GRU runs every step, teacher steps included, with what was executed.

`finish` returns the batch for PPO: the storage (or its first `steps` steps, a rollout cut short)
with the critic's value after the last step as the bootstrap value; `after_update` carries the
last observation over to index 0. Observations go to the policy's device once per step; the
actions go back to the CPU for the environments. `RolloutTimes` adds up, per phase, the seconds
spent (policy inference, teacher, environment step, observation conversion and storage).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple, Protocol

import numpy as np
import torch
from torch.distributions import Categorical

from xgx.algo import bootstrap
from xgx.algo.storage import RolloutStorage
from xgx.policy.actor_critic import Obs, RecurrentActorCritic


class Proposal(NamedTuple):
    """The teacher's answer for N environments: `mask` (N,) bool, True where it acts, and
    `actions` (N,) long, its action there (any valid action id elsewhere: not executed)."""

    actions: torch.Tensor
    mask: torch.Tensor


Teacher = Callable[[dict[str, np.ndarray]], Proposal]
"""The environments' latest observation (numpy, batched) -> the teacher's `Proposal`."""


class VectorEnv(Protocol):
    """What the loop needs of a Gymnasium vector env (SAME_STEP autoreset)."""

    def step(self, actions: np.ndarray) -> tuple[Any, Any, Any, Any, dict[str, Any]]: ...


class Transition(NamedTuple):
    """One vector step as the env returned it (numpy (N,) arrays), for the trainer's episode
    accounting: `truncated` is already cleared where `terminated`."""

    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    info: dict[str, Any]


@dataclass
class RolloutTimes:
    """Seconds spent per phase since `reset` (wall clock, this process)."""

    policy_s: float = 0.0
    """policy forward passes (acting, truncation and rollout-end bootstrap) and sampling"""
    teacher_s: float = 0.0
    """the teacher's proposals, where the trainer computes them"""
    env_s: float = 0.0
    """`envs.step` (simulation, rendering and what the env workers run: a guided wrapper)"""
    obs_s: float = 0.0
    """numpy -> torch, to the device, `policy.prepare`, and the writes into the storage"""

    def reset(self) -> None:
        for f in fields(self):
            setattr(self, f.name, 0.0)


def sample_actions(
    dist: Categorical, generators: Sequence[torch.Generator] | None = None
) -> torch.Tensor:
    """(N,) actions drawn from `dist` on the CPU, with `generators[i]` for environment i or, with
    none, torch's global stream (one draw for all: what `Categorical.sample` does)."""
    probs = dist.probs.detach().cpu()
    if generators is None:
        return torch.multinomial(probs, 1, True)[:, 0]
    return torch.stack(
        [torch.multinomial(probs[i], 1, generator=g)[0] for i, g in enumerate(generators)]
    )


def no_teacher(num_envs: int) -> Proposal:
    """The proposal of plain PPO: the explorer acts everywhere."""
    return Proposal(
        torch.zeros(num_envs, dtype=torch.long), torch.zeros(num_envs, dtype=torch.bool)
    )


@dataclass
class Collector:
    """The rollout loop's state between updates; see the module docstring. Build it with
    `Collector.start`."""

    envs: VectorEnv
    policy: RecurrentActorCritic
    storage: RolloutStorage
    obs: dict[str, np.ndarray]
    """the environments' latest observation, as they returned it"""
    keys: tuple[str, ...]
    """the observation keys the policy reads"""
    teacher: Teacher | None = None
    times: RolloutTimes = field(default_factory=RolloutTimes)

    @classmethod
    def start(
        cls,
        envs: VectorEnv,
        first_obs: dict[str, np.ndarray],
        policy: RecurrentActorCritic,
        num_steps: int,
        keys: Sequence[str] | None = None,
        teacher: Teacher | None = None,
    ) -> Collector:
        """Storage for `num_steps` steps on the policy's device, starting from the observation
        of a fresh reset; `keys` defaults to all of the observation's."""
        names = tuple(keys) if keys is not None else tuple(first_obs)
        device = policy.device
        obs = to_policy(policy, first_obs, names, device)
        n = len(next(iter(obs.values())))
        storage = RolloutStorage.allocate(
            num_steps, n, obs, (policy.num_layers, policy.hidden_size), device
        )
        storage.set_first(
            obs,
            policy.initial_hidden(n),
            torch.ones(n, dtype=torch.bool),
            torch.zeros(n, dtype=torch.long),
        )
        return cls(envs, policy, storage, first_obs, names, teacher)

    @property
    def num_envs(self) -> int:
        return self.storage.num_envs

    @property
    def device(self) -> torch.device:
        return self.storage.actions.device

    @torch.no_grad()
    def collect(
        self,
        steps: int,
        generators: Sequence[torch.Generator] | None = None,
        until: Callable[[int], bool] | None = None,
    ) -> list[Transition]:
        """Up to `steps` vector steps into the storage from its index 0; `until(t)`, asked
        before step t, ends the rollout early when True (a signal, DD-PPO's preemption).
        Returns one `Transition` per step taken."""
        st, policy, times, n = self.storage, self.policy, self.times, self.num_envs
        out: list[Transition] = []
        for t in range(steps):
            if until is not None and until(t):
                break
            t0 = time.perf_counter()
            hidden, start, prev = st.hidden[t], st.episode_start[t], st.prev_actions[t]
            logits, values, next_hidden = policy.forward_step(
                {k: v[t] for k, v in st.obs.items()}, hidden, start, prev
            )
            dist = Categorical(logits=logits)
            sampled = sample_actions(dist, generators)
            t1 = time.perf_counter()
            proposal = self.teacher(self.obs) if self.teacher is not None else no_teacher(n)
            executed = torch.where(proposal.mask, proposal.actions, sampled)
            t2 = time.perf_counter()
            self.obs, reward, terminated, truncated, info = self.envs.step(executed.numpy())
            truncated = truncated & ~terminated
            t3 = time.perf_counter()
            executed_d = executed.to(self.device)
            final_values = bootstrap.final_values(
                policy, info, truncated, next_hidden, executed_d, self.keys
            )
            logprobs = dist.log_prob(executed_d)
            sampled_logprobs = dist.log_prob(sampled.to(self.device))
            t4 = time.perf_counter()
            st.insert(
                actions=executed_d,
                logprobs=logprobs,
                sampled_logprobs=sampled_logprobs,
                values=values,
                rewards=torch.as_tensor(reward, dtype=torch.float32),
                terminated=torch.as_tensor(terminated),
                truncated=torch.as_tensor(truncated),
                final_values=final_values,
                teacher=proposal.mask,
                next_obs=to_policy(policy, self.obs, self.keys, self.device),
                next_hidden=next_hidden,
            )
            t5 = time.perf_counter()
            times.policy_s += (t1 - t0) + (t4 - t3)
            times.teacher_s += t2 - t1
            times.env_s += t3 - t2
            times.obs_s += t5 - t4
            out.append(Transition(reward, terminated, truncated, info))
        return out

    @torch.no_grad()
    def finish(self, steps: int) -> RolloutStorage:
        """The batch PPO learns from: the first `steps` steps with the critic's value of the
        observation after them as the bootstrap value (`values[steps]`)."""
        t0 = time.perf_counter()
        st = self.storage
        batch = st if steps == st.num_steps else st.prefix(max(steps, 1))
        _, last_values, _ = self.policy.forward_step(
            {k: v[-1] for k, v in batch.obs.items()},
            batch.hidden[-1],
            batch.episode_start[-1],
            batch.prev_actions[-1],
        )
        batch.values[-1] = last_values
        self.times.policy_s += time.perf_counter() - t0
        return batch

    def after_update(self, batch: RolloutStorage) -> None:
        """Carry the observation after `batch` (from `finish`) over to index 0."""
        batch.after_update()
        self.storage.step = 0  # a prefix's after_update resets the prefix's counter only


def to_policy(
    policy: RecurrentActorCritic,
    obs: dict[str, np.ndarray],
    keys: Sequence[str],
    device: torch.device,
) -> Obs:
    """Batched numpy observations -> the policy's prepared input on `device` (no copy of the
    numpy arrays on the CPU before `prepare`)."""
    return policy.prepare({k: torch.as_tensor(np.asarray(obs[k])).to(device) for k in keys})
