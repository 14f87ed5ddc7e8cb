"""Training rewards of ObjectNav other than the task's own (`xgx train --reward`).

`ObjectNavEnv` pays the paper's sparse reward: 1 when the episode ends in success, else 0
(DESIGN section 2). The choices here change what a trainer is paid and nothing else (the
observations, the episode's end and `info["metrics"]` are the env's):

- `success`: the env's reward, unchanged (the paper's; the default).
- `spl`: at the end of a successful episode, its SPL (success x geodesic / max(path, geodesic),
  in [0, 1]) instead of 1; 0 otherwise. The same sparse reward, graded by how direct the path
  was: when nearly every episode succeeds (the scaled XGX runs' 0.88-0.90 training success),
  success alone pays a detour and a direct path the same (up to the discount), and this pays
  the metric the agent is judged by. A shaped reward: its results are labelled as such.
"""

from __future__ import annotations

from typing import Any, Literal

import gymnasium as gym

Reward = Literal["success", "spl"]
REWARDS: tuple[Reward, ...] = ("success", "spl")


class SPLReward(gym.Wrapper[Any, Any, Any, Any]):
    """Pays a successful episode's SPL (`info["metrics"]["spl"]`) at its last step instead of
    the env's 1; every other step's reward (0) is the env's."""

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        paid = float(reward)
        if paid > 0:  # the env pays only success, at the episode's end (with its metrics)
            paid = float(info["metrics"]["spl"])
        return obs, paid, terminated, truncated, info


def with_reward(env: gym.Env[Any, Any], reward: Reward) -> gym.Env[Any, Any]:
    """`env` paying `reward` (see the module docstring); ValueError for another name."""
    if reward == "success":
        return env
    if reward == "spl":
        return SPLReward(env)
    raise ValueError(f"reward must be one of {', '.join(REWARDS)}; got {reward!r}")
