"""Rollout storage for recurrent PPO with teacher forcing (DESIGN section 6).

Time-major tensors. `T` = rollout length, `N` = number of environments:

| field | shape | meaning |
|---|---|---|
| `obs[k]` | (T + 1, N, ...) | observation k before step t; index T is the next rollout's first |
| `hidden` | (T + 1, N, L, H) | recurrent state *before* step t |
| `episode_start` | (T + 1, N) bool | obs t is the first of an episode |
| `prev_actions` | (T + 1, N) long | executed action before obs t (ignored where episode_start) |
| `actions` | (T, N) long | the *executed* action (the exploit module's on teacher steps) |
| `logprobs` | (T, N) | log pi_old(executed action), the paper's ratio denominator |
| `sampled_logprobs` | (T, N) | log pi_old(explorer's sampled action), the released code's choice |
| `values` | (T + 1, N) | critic values; index T is the bootstrap value |
| `rewards` | (T, N) | reward of transition t |
| `terminated`, `truncated` | (T, N) bool | Gymnasium's episode ends after step t |
| `final_values` | (T, N) | critic value of the final observation where `truncated` |
| `teacher` | (T, N) bool | the exploit module chose action t |

No sentinels: every flag is a real boolean tensor.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import torch


@dataclass
class RolloutStorage:
    """A fixed-size recurrent rollout buffer; see the module docstring for the fields."""

    obs: dict[str, torch.Tensor]
    hidden: torch.Tensor
    episode_start: torch.Tensor
    prev_actions: torch.Tensor
    actions: torch.Tensor
    logprobs: torch.Tensor
    sampled_logprobs: torch.Tensor
    values: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    final_values: torch.Tensor
    teacher: torch.Tensor
    step: int = 0

    @classmethod
    def allocate(
        cls,
        num_steps: int,
        num_envs: int,
        obs_example: Mapping[str, torch.Tensor],
        hidden_shape: tuple[int, int],
        device: torch.device | str = "cpu",
    ) -> RolloutStorage:
        """Zeroed storage on `device`; `obs_example[k]` is a (N, ...) batch giving shape and
        dtype."""
        t, n = num_steps, num_envs

        def zeros(*shape: int, dtype: torch.dtype = torch.float32) -> torch.Tensor:
            return torch.zeros(*shape, dtype=dtype, device=device)

        return cls(
            obs={k: zeros(t + 1, *v.shape, dtype=v.dtype) for k, v in obs_example.items()},
            hidden=zeros(t + 1, n, *hidden_shape),
            episode_start=zeros(t + 1, n, dtype=torch.bool),
            prev_actions=zeros(t + 1, n, dtype=torch.long),
            actions=zeros(t, n, dtype=torch.long),
            logprobs=zeros(t, n),
            sampled_logprobs=zeros(t, n),
            values=zeros(t + 1, n),
            rewards=zeros(t, n),
            terminated=zeros(t, n, dtype=torch.bool),
            truncated=zeros(t, n, dtype=torch.bool),
            final_values=zeros(t, n),
            teacher=zeros(t, n, dtype=torch.bool),
        )

    @property
    def num_steps(self) -> int:
        return int(self.actions.shape[0])

    @property
    def num_envs(self) -> int:
        return int(self.actions.shape[1])

    def set_first(
        self,
        obs: Mapping[str, torch.Tensor],
        hidden: torch.Tensor,
        episode_start: torch.Tensor,
        prev_actions: torch.Tensor,
    ) -> None:
        """Write the observation the next rollout starts from (index 0)."""
        for k, v in obs.items():
            self.obs[k][0].copy_(v)
        self.hidden[0].copy_(hidden)
        self.episode_start[0].copy_(episode_start)
        self.prev_actions[0].copy_(prev_actions)
        self.step = 0

    def insert(
        self,
        *,
        actions: torch.Tensor,
        logprobs: torch.Tensor,
        sampled_logprobs: torch.Tensor,
        values: torch.Tensor,
        rewards: torch.Tensor,
        terminated: torch.Tensor,
        truncated: torch.Tensor,
        final_values: torch.Tensor,
        teacher: torch.Tensor,
        next_obs: Mapping[str, torch.Tensor],
        next_hidden: torch.Tensor,
    ) -> None:
        """Record step t (all (N,) tensors) and the observation that follows it."""
        t = self.step
        self.actions[t] = actions
        self.logprobs[t] = logprobs
        self.sampled_logprobs[t] = sampled_logprobs
        self.values[t] = values
        self.rewards[t] = rewards
        self.terminated[t] = terminated
        self.truncated[t] = truncated
        self.final_values[t] = final_values
        self.teacher[t] = teacher
        for k, v in next_obs.items():
            self.obs[k][t + 1].copy_(v)
        self.hidden[t + 1].copy_(next_hidden)
        self.episode_start[t + 1] = terminated | truncated
        self.prev_actions[t + 1] = actions
        self.step = t + 1

    def after_update(self) -> None:
        """Carry the last observation over as the first of the next rollout."""
        self.set_first(
            {k: v[-1] for k, v in self.obs.items()},
            self.hidden[-1],
            self.episode_start[-1],
            self.prev_actions[-1],
        )

    def prefix(self, steps: int) -> RolloutStorage:
        """The first `steps` steps (views, sharing memory): a rollout cut short by DD-PPO's
        preemption. Its `after_update` carries observation `steps` over to index 0."""
        if not 1 <= steps <= self.num_steps:
            raise ValueError(f"prefix of {steps} steps from a rollout of {self.num_steps}")
        t = steps
        return RolloutStorage(
            obs={k: v[: t + 1] for k, v in self.obs.items()},
            hidden=self.hidden[: t + 1],
            episode_start=self.episode_start[: t + 1],
            prev_actions=self.prev_actions[: t + 1],
            actions=self.actions[:t],
            logprobs=self.logprobs[:t],
            sampled_logprobs=self.sampled_logprobs[:t],
            values=self.values[: t + 1],
            rewards=self.rewards[:t],
            terminated=self.terminated[:t],
            truncated=self.truncated[:t],
            final_values=self.final_values[:t],
            teacher=self.teacher[:t],
            step=min(self.step, t),
        )

    def env_minibatches(
        self, num_minibatches: int, generator: torch.Generator | None = None
    ) -> Iterator[torch.Tensor]:
        """Random disjoint sets of environment indices: recurrent minibatches split along
        environments, never along time, so each keeps whole sequences."""
        perm = torch.randperm(self.num_envs, generator=generator)
        yield from perm.chunk(num_minibatches)
