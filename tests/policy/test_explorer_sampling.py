"""How the explorer samples (`PolicyExplorer`, options of `--agent policy`): the temperature (1
is the policy's own distribution, exactly as before the option existed; T samples from
p**(1/T) renormalised; a forbidden action stays at probability exactly 0) and `unstick_m` (after
a MOVE_FORWARD that did not move the agent, by GPS, the next action is not MOVE_FORWARD)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from xgx.agents.policy_agent import PolicyExplorer
from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.task.spec import MOVE_FORWARD, STOP, TURN_LEFT


def _policy(forbid: tuple[int, ...] = ()) -> torch.nn.Module:
    torch.manual_seed(0)
    policy = build_objectnav_policy(PolicyConfig(image_hw=(32, 32), hidden_size=16))
    with torch.no_grad():  # a spread-out distribution, so the temperature has work to do
        policy.actor.bias.copy_(torch.linspace(-0.6, 0.6, policy.num_actions))
    policy.forbid_actions(forbid)
    return policy


def _observations(n: int) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(0)
    return [
        {
            "rgb": rng.integers(0, 256, (32, 32, 3), dtype=np.uint8),
            "depth": rng.uniform(0.5, 5.0, (32, 32, 1)).astype(np.float32),
            "objectgoal": np.array([i % 6]),
            "gps": rng.normal(size=2).astype(np.float32),
            "compass": rng.uniform(-3, 3, 1).astype(np.float32),
        }
        for i in range(n)
    ]


def _run(explorer: PolicyExplorer, obs: list[dict[str, np.ndarray]]) -> tuple[list[int], list]:
    actions, probs = [], []
    for o in obs:
        actions.append(explorer.act(o))
        probs.append(explorer.last_probs.copy())
    return actions, probs


def test_temperature_one_is_the_policy_own_sampling() -> None:
    obs = _observations(40)
    default = _run(PolicyExplorer(_policy(), seed=5), obs)
    one = _run(PolicyExplorer(_policy(), seed=5, temperature=1.0), obs)
    assert default[0] == one[0]
    assert all(np.array_equal(a, b) for a, b in zip(default[1], one[1], strict=True))


def test_temperature_sharpens_as_p_to_the_power_one_over_t() -> None:
    obs = _observations(12)
    _, base = _run(PolicyExplorer(_policy(), seed=1), obs)
    _, sharp = _run(PolicyExplorer(_policy(), seed=1, temperature=0.5), obs)
    # step 0 only: later steps feed back each explorer's own sampled action
    expected = base[0] ** 2 / (base[0] ** 2).sum()
    np.testing.assert_allclose(sharp[0], expected, rtol=1e-5, atol=1e-7)
    assert sharp[0].max() > base[0].max()


def test_a_cold_explorer_takes_the_argmax_and_a_forbidden_action_stays_impossible() -> None:
    obs = _observations(30)
    greedy = _run(PolicyExplorer(_policy((STOP,)), deterministic=True, seed=2), obs)[0]
    cold, probs = _run(PolicyExplorer(_policy((STOP,)), seed=2, temperature=0.01), obs)
    assert cold == greedy
    assert all(p[STOP] == 0.0 for p in probs)
    warm = _run(PolicyExplorer(_policy((STOP,)), seed=2, temperature=3.0), obs)[1]
    assert all(p[STOP] == 0.0 and np.isfinite(p).all() for p in warm)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_a_temperature_that_is_not_positive_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="temperature must be > 0"):
        PolicyExplorer(_policy(), temperature=bad)


def test_unstick_forbids_forward_after_a_blocked_forward_only() -> None:
    policy = _policy()
    with torch.no_grad():
        policy.actor.bias[MOVE_FORWARD] = 3.0  # forward is the likeliest action
    explorer = PolicyExplorer(policy, seed=0, unstick_m=0.1)
    obs = _observations(4)
    for o in obs:
        o["gps"] = np.zeros(2, np.float32)
    explorer.act(obs[0])  # no earlier position: nothing is blocked
    assert explorer.last_probs[MOVE_FORWARD] > 0.5
    explorer.observe(MOVE_FORWARD)  # executed forward ...
    explorer.act(obs[1])  # ... and the GPS did not move: blocked
    assert explorer.last_probs[MOVE_FORWARD] == 0.0
    np.testing.assert_allclose(explorer.last_probs.sum(), 1.0, rtol=1e-6)
    explorer.observe(TURN_LEFT)
    explorer.act(obs[2])  # a turn does not move the agent either, and is no collision
    assert explorer.last_probs[MOVE_FORWARD] > 0.5
    explorer.observe(MOVE_FORWARD)
    obs[3]["gps"] = np.array([0.25, 0.0], np.float32)  # forward moved a step: free
    explorer.act(obs[3])
    assert explorer.last_probs[MOVE_FORWARD] > 0.5


def test_unstick_off_by_default_and_reset_forgets_the_position() -> None:
    obs = _observations(20)
    for o in obs:
        o["gps"] = np.zeros(2, np.float32)  # never moves: every forward is blocked
    plain = _run(PolicyExplorer(_policy(), seed=4), obs)
    off = _run(PolicyExplorer(_policy(), seed=4, unstick_m=0.0), obs)
    assert plain[0] == off[0]
    explorer = PolicyExplorer(_policy(), seed=4, unstick_m=0.1)
    explorer.act(obs[0])
    explorer.observe(MOVE_FORWARD)
    explorer.reset()
    explorer.act(obs[1])  # a new episode: no last position
    assert explorer.last_probs[MOVE_FORWARD] > 0.0
