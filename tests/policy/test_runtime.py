"""How a policy's inference step runs (`xgx.policy.runtime`): the straight-line `forward_step`
is `forward_sequence` on one step bit for bit; ONNX Runtime gives the eager numbers within float
rounding, one session per input signature, a forbidden action still at probability exactly 0;
`policy_agent` runs checkpoints under ONNX Runtime and a policy passed in eagerly."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from xgx.agents.policy_agent import PolicyExplorer, load_policy, policy_agent
from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.policy.runtime import DEFAULT_POLICY_RUNTIME, PolicyStep
from xgx.task.spec import STOP


def random_inputs(
    batch: int, hw: int = 32, seed: int = 0
) -> tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    obs = {
        "rgb": torch.randint(0, 256, (batch, hw, hw, 3), dtype=torch.uint8, generator=g),
        "depth": torch.rand(batch, hw, hw, 1, generator=g) * 5.0,
        "objectgoal": torch.randint(0, 6, (batch, 1), generator=g),
        "gps": torch.randn(batch, 2, generator=g),
        "compass": torch.randn(batch, 1, generator=g),
    }
    hidden = torch.randn(batch, 1, 16, generator=g)
    start = torch.arange(batch) % 2 == 0  # a mix of first and later steps
    prev = torch.randint(0, 6, (batch,), generator=g)
    return obs, hidden, start, prev


def small_policy(forbid: tuple[int, ...] = ()) -> RecurrentActorCritic:
    torch.manual_seed(0)
    policy = build_objectnav_policy(PolicyConfig(image_hw=(32, 32), hidden_size=16))
    policy.forbid_actions(forbid)
    return policy.eval()


def test_forward_step_is_forward_sequence_on_one_step_bit_for_bit() -> None:
    policy = small_policy((STOP,))
    obs, hidden, start, prev = random_inputs(3)
    with torch.no_grad():
        step = policy.forward_step(obs, hidden, start, prev)
        seq_obs = {k: v.unsqueeze(0) for k, v in obs.items()}
        logits, values, h = policy.forward_sequence(
            seq_obs, hidden, start.unsqueeze(0), prev.unsqueeze(0)
        )
    assert torch.equal(step[0], logits[0]) and torch.equal(step[1], values[0])
    assert torch.equal(step[2], h)


def test_onnx_runtime_gives_the_eager_step_within_float_rounding() -> None:
    policy = small_policy((STOP,))
    eager, onnx = PolicyStep(policy, "eager"), PolicyStep(policy, "onnxruntime")
    for batch, seed in ((1, 0), (3, 1), (1, 2)):
        obs, hidden, start, prev = random_inputs(batch, seed=seed)
        with torch.no_grad():
            want = eager(obs, hidden, start, prev)
        got = onnx(obs, hidden, start, prev)
        for g, w in zip(got, want, strict=True):
            assert g.shape == w.shape and g.dtype == w.dtype == torch.float32
        finite = torch.isfinite(want[0])
        assert torch.equal(finite, torch.isfinite(got[0]))  # STOP's logit stays -inf
        assert torch.allclose(got[0][finite], want[0][finite], atol=1e-5, rtol=0)
        assert torch.allclose(got[1], want[1], atol=1e-5, rtol=0)
        assert torch.allclose(got[2], want[2], atol=1e-5, rtol=0)
        assert (torch.softmax(got[0], -1)[:, STOP] == 0).all()
    assert len(onnx._sessions) == 2  # batch 1 twice, batch 3 once
    obs, hidden, start, prev = random_inputs(1, hw=48, seed=3)  # resized by 1.5: not a factor
    with torch.no_grad():
        want = eager(obs, hidden, start, prev)
    assert torch.allclose(onnx(obs, hidden, start, prev)[1], want[1], atol=1e-5, rtol=0)
    with pytest.raises(ValueError, match="policy runtime must be one of eager, onnxruntime"):
        PolicyStep(policy, "tvm")  # type: ignore[arg-type]


def test_onnx_runtime_follows_the_recurrent_state_like_eager() -> None:
    """Ten steps of one environment, each step's hidden state fed back: the two runtimes stay
    within float rounding, and sampling from them with the same stream gives the same actions."""
    policy = small_policy()
    explorers = [PolicyExplorer(policy, seed=3, runtime=r) for r in ("eager", "onnxruntime")]
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs = {
            "rgb": rng.integers(0, 256, (32, 32, 3), dtype=np.uint8),
            "depth": rng.uniform(0, 5, (32, 32, 1)).astype(np.float32),
            "objectgoal": np.array([2]),
            "gps": rng.normal(size=2).astype(np.float32),
            "compass": rng.normal(size=1).astype(np.float32),
        }
        actions = [e.act(obs) for e in explorers]
        assert actions[0] == actions[1]
        probs = [e.last_probs for e in explorers]
        assert probs[0] is not None and probs[1] is not None
        assert np.allclose(probs[0], probs[1], atol=1e-6)
        assert torch.allclose(explorers[0].hidden, explorers[1].hidden, atol=1e-5)


def test_policy_agent_runs_checkpoints_under_onnx_runtime_and_passed_policies_eagerly(
    tmp_path: Path,
) -> None:
    pcfg = PolicyConfig(image_hw=(32, 32), hidden_size=16)
    torch.manual_seed(0)
    path = tmp_path / "policy.pt"
    state = {"model": build_objectnav_policy(pcfg).state_dict(), "policy_config": asdict(pcfg)}
    torch.save(state, path)
    env = SimpleNamespace(unwrapped=SimpleNamespace())
    loaded = policy_agent(env, checkpoint=str(path))
    assert isinstance(loaded, PolicyExplorer)
    assert loaded.step.runtime == DEFAULT_POLICY_RUNTIME == "onnxruntime"
    eager = policy_agent(env, checkpoint=str(path), policy_runtime="eager")
    assert isinstance(eager, PolicyExplorer) and eager.step.runtime == "eager"
    passed = policy_agent(env, policy=load_policy(path)[0])
    assert isinstance(passed, PolicyExplorer) and passed.step.runtime == "eager"
