"""How a trained policy's inference step runs on CPU: eager PyTorch or ONNX Runtime.

`PolicyStep(policy, runtime)` is called like `RecurrentActorCritic.forward_step`, on one
batch of single steps (N environments): (obs, hidden (N, L, H), episode_start (N,),
prev_actions (N,)) -> (logits (N, A), values (N,), hidden (N, L, H)), all CPU tensors for
`onnxruntime`. Runtimes (`POLICY_RUNTIMES`):

- `eager`: `forward_step` itself. The only choice for a policy whose weights change (a trainer's
  rollouts and in-training evaluation) and on CUDA.
- `onnxruntime`: the step from the encoder's prepared input (`RecurrentActorCritic.prepare`,
  which stays eager: its resize to the policy's resolution from any camera's, bit for bit)
  exported to ONNX (in memory, one session per input signature: keys, shapes and dtypes, made
  on first use) and run by ONNX Runtime on one thread (`xgx.utils.onnx`). The weights are those of the export: a policy trained on afterwards
  needs a new `PolicyStep`. Logits within about 1e-6 of the eager ones; a forbidden action's
  logit stays -inf, so its probability is still exactly 0. About 4x less time per step at
  batch 1 on one core for the cpu preset (`results/objectnav/policy_runtime/`).
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import nn

from xgx.policy.actor_critic import Obs, RecurrentActorCritic
from xgx.utils.onnx import OnnxSession

PolicyRuntime = Literal["eager", "onnxruntime"]
POLICY_RUNTIMES: tuple[PolicyRuntime, ...] = ("eager", "onnxruntime")
"""how a policy's inference step runs (`PolicyStep`)"""

DEFAULT_POLICY_RUNTIME: PolicyRuntime = "onnxruntime"
"""the runtime of a policy loaded from a checkpoint for inference unless one is asked for
(`xgx.agents.policy_agent`): the fastest on CPU, with the same record for every episode as
`eager` on the evaluations checked (`results/objectnav/policy_runtime/`)"""

STEP_INPUTS = ("hidden", "episode_start", "prev_actions")
STEP_OUTPUTS = ("logits", "values", "hidden_out")


def check_policy_runtime(runtime: str) -> PolicyRuntime:
    """`runtime` if it is one of `POLICY_RUNTIMES`, else ValueError (one line)."""
    if runtime not in POLICY_RUNTIMES:
        raise ValueError(
            f"policy runtime must be one of {', '.join(POLICY_RUNTIMES)}; got {runtime!r}"
        )
    return runtime


class _StepModule(nn.Module):
    """`forward_step` with positional tensor arguments (observations first, in `keys` order),
    which is what the ONNX exporter traces."""

    def __init__(self, policy: RecurrentActorCritic, keys: tuple[str, ...]) -> None:
        super().__init__()
        self.policy = policy
        self.keys = keys

    def forward(self, *args: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        n = len(self.keys)
        obs = dict(zip(self.keys, args[:n], strict=True))
        hidden, episode_start, prev_actions = args[n:]
        return self.policy.forward_step(obs, hidden, episode_start, prev_actions)


Signature = tuple[tuple[str, tuple[int, ...], torch.dtype], ...]


class PolicyStep:
    """`policy.forward_step` under `runtime` (see the module docstring)."""

    def __init__(self, policy: RecurrentActorCritic, runtime: PolicyRuntime = "eager") -> None:
        self.policy = policy
        self.runtime: PolicyRuntime = check_policy_runtime(runtime)
        self._sessions: dict[Signature, OnnxSession] = {}

    def __call__(
        self,
        obs: Obs,
        hidden: torch.Tensor,
        episode_start: torch.Tensor,
        prev_actions: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        if self.runtime == "eager" or self.policy.device.type != "cpu":
            return self.policy.forward_step(obs, hidden, episode_start, prev_actions)
        obs = self.policy.prepare(obs)  # eager: resizing to any resolution, bit for bit
        keys = tuple(sorted(obs))
        args = (*(obs[k] for k in keys), hidden, episode_start, prev_actions)
        names = (*keys, *STEP_INPUTS)
        signature = tuple((n, tuple(a.shape), a.dtype) for n, a in zip(names, args, strict=True))
        session = self._sessions.get(signature)
        if session is None:
            session = self._sessions[signature] = OnnxSession(
                _StepModule(self.policy, keys).eval(), args, names, STEP_OUTPUTS
            )
        logits, values, hidden_out = session(*args)
        return logits, values, hidden_out
