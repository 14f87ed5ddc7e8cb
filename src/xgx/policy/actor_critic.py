"""Recurrent actor-critic shared by every task: encoder -> GRU -> linear actor and critic heads.

Shapes: a batch of single steps is (N, ...); a rollout is time-major (T, N, ...). The recurrent
state is (N, num_layers, hidden_size), environment-major so that it can be sliced by environment
like every other rollout tensor. `episode_start[t, i]` is True when observation t of environment
i is the first of an episode: the hidden state is zeroed before that step and the previous
action is "none" (id 0 of the embedding, real actions are shifted by one).

The encoder is any module mapping a dict of (B, ...) observation tensors to (B, feature_dim)
features; the task supplies it (a small grid CNN for MiniGrid, a ResNet for ObjectNav). An
encoder may split off the part of its work that has no weights as `prepare(obs)` (e.g. uint8
HWC images to the network's float CHW input): `RecurrentActorCritic.prepare` runs it once per
observation, rollouts store what it returns, and the encoder takes raw or prepared batches
alike, so the learner does not redo it in every epoch.

`forbid_actions(ids)` sets those actions' logits to -inf in every forward pass (their
probability is exactly 0 when sampling, in `evaluate_actions` and at inference): ObjectNav's
`stop_owner=exploit` (`xgx.policy.stop`). The set is not part of the state dict; checkpoints
record the ownership that implies it.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.distributions import Categorical

Obs = dict[str, torch.Tensor]


def _flatten_time(obs: Obs) -> tuple[Obs, int, int]:
    first = next(iter(obs.values()))
    steps, envs = first.shape[:2]
    return {k: v.reshape(steps * envs, *v.shape[2:]) for k, v in obs.items()}, steps, envs


class RecurrentActorCritic(nn.Module):
    """Actor-critic with a GRU core.

    Args:
        encoder: observations -> (B, feature_dim).
        feature_dim: width of the encoder's output.
        num_actions: size of the discrete action space.
        hidden_size: GRU width.
        num_layers: GRU depth.
        prev_action_dim: width of the previous-action embedding, 0 to disable.
    """

    def __init__(
        self,
        encoder: nn.Module,
        feature_dim: int,
        num_actions: int,
        hidden_size: int = 128,
        num_layers: int = 1,
        prev_action_dim: int = 0,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.num_actions = num_actions
        self.hidden_size = hidden_size
        self.num_layers = num_layers
        self.prev_action_embed = (
            nn.Embedding(num_actions + 1, prev_action_dim) if prev_action_dim > 0 else None
        )
        self.gru = nn.GRU(feature_dim + prev_action_dim, hidden_size, num_layers)
        self.actor = nn.Linear(hidden_size, num_actions)
        self.critic = nn.Linear(hidden_size, 1)
        nn.init.orthogonal_(self.actor.weight, gain=0.01)
        nn.init.zeros_(self.actor.bias)
        nn.init.orthogonal_(self.critic.weight, gain=1.0)
        nn.init.zeros_(self.critic.bias)
        self.register_buffer(
            "forbidden", torch.zeros(num_actions, dtype=torch.bool), persistent=False
        )
        self.forbidden: torch.Tensor
        self._any_forbidden = False

    def forbid_actions(self, actions: tuple[int, ...] | list[int]) -> None:
        """Exactly these actions get logit -inf from now on (an empty list allows every one)."""
        mask = torch.zeros(self.num_actions, dtype=torch.bool, device=self.forbidden.device)
        mask[list(actions)] = True
        if bool(mask.all()):
            raise ValueError("forbid_actions: at least one action must stay allowed")
        self.forbidden = mask
        self._any_forbidden = bool(mask.any())

    @property
    def forbidden_actions(self) -> tuple[int, ...]:
        return tuple(int(a) for a in self.forbidden.nonzero().flatten().tolist())

    def _logits(self, core: torch.Tensor) -> torch.Tensor:
        logits = self.actor(core)
        if self._any_forbidden:
            logits = logits.masked_fill(self.forbidden, -torch.inf)
        return logits

    def initial_hidden(self, num_envs: int) -> torch.Tensor:
        """Zero recurrent state, (N, num_layers, hidden_size), on the policy's device."""
        return torch.zeros(num_envs, self.num_layers, self.hidden_size, device=self.device)

    @property
    def device(self) -> torch.device:
        return self.actor.weight.device

    def prepare(self, obs: Obs) -> Obs:
        """The encoder's weight-free input preparation (`encoder.prepare`; none: `obs` as is)."""
        prepare = getattr(self.encoder, "prepare", None)
        return obs if prepare is None else prepare(obs)

    def _inputs(
        self, obs: Obs, prev_actions: torch.Tensor, episode_start: torch.Tensor
    ) -> torch.Tensor:
        features = self.encoder(obs)
        if self.prev_action_embed is None:
            return features
        prev = torch.where(episode_start, torch.zeros_like(prev_actions), prev_actions + 1)
        return torch.cat([features, self.prev_action_embed(prev)], dim=-1)

    def forward_sequence(
        self,
        obs: Obs,
        hidden: torch.Tensor,
        episode_start: torch.Tensor,
        prev_actions: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Run a (T, N) rollout: logits (T, N, A), values (T, N), final hidden (N, L, H).

        The GRU runs over maximal segments in which no environment starts an episode (the
        habitat-baselines trick): one C++ call per segment instead of one per step.
        """
        flat, steps, envs = _flatten_time(obs)
        x = self._inputs(flat, prev_actions.reshape(-1), episode_start.reshape(-1))
        x = x.reshape(steps, envs, -1)
        h = hidden.transpose(0, 1).contiguous()  # (L, N, H)
        starts = episode_start.any(dim=1).nonzero().flatten().tolist()
        bounds = sorted({0, *starts, steps})
        outputs = []
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            keep = (~episode_start[a]).to(h.dtype).view(1, envs, 1)
            out, h = self.gru(x[a:b], h * keep)
            outputs.append(out)
        core = torch.cat(outputs, dim=0)
        return self._logits(core), self.critic(core).squeeze(-1), h.transpose(0, 1)

    def forward_step(
        self,
        obs: Obs,
        hidden: torch.Tensor,
        episode_start: torch.Tensor,
        prev_actions: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One step for N environments: logits (N, A), values (N,), hidden (N, L, H).

        The same operations as `forward_sequence` on a rollout of one step, without its
        data-dependent segmenting, so that it traces (`xgx.policy.runtime` exports it)."""
        x = self._inputs(obs, prev_actions, episode_start)
        keep = (~episode_start).to(hidden.dtype).view(1, -1, 1)
        core, h = self.gru(x.unsqueeze(0), hidden.transpose(0, 1) * keep)
        return self._logits(core[0]), self.critic(core[0]).squeeze(-1), h.transpose(0, 1)

    @torch.no_grad()
    def act(
        self,
        obs: Obs,
        hidden: torch.Tensor,
        episode_start: torch.Tensor,
        prev_actions: torch.Tensor,
        deterministic: bool = False,
    ) -> tuple[torch.Tensor, Categorical, torch.Tensor, torch.Tensor]:
        """Sample (or argmax) actions: (actions (N,), distribution, values (N,), hidden)."""
        logits, values, h = self.forward_step(obs, hidden, episode_start, prev_actions)
        dist = Categorical(logits=logits)
        actions = logits.argmax(dim=-1) if deterministic else dist.sample()
        return actions, dist, values, h

    def evaluate_actions(
        self,
        obs: Obs,
        hidden: torch.Tensor,
        episode_start: torch.Tensor,
        prev_actions: torch.Tensor,
        actions: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Log-probs (T, N), entropies (T, N) and values (T, N) of stored actions (T, N)."""
        logits, values, _ = self.forward_sequence(obs, hidden, episode_start, prev_actions)
        dist = Categorical(logits=logits)
        return dist.log_prob(actions), dist.entropy(), values
