"""Where an environment worker's time goes: `StepSeconds` adds the seconds its env's `step` or
`reset` took to that call's `info`, so that the trainer can split `envs.step` into parts without
touching the environments (`xgx train` wraps `ObjectNavEnv` as `sim_seconds` and the guided
wrapper around it as `worker_seconds`: the difference is the switch and the exploit module).

Gymnasium's vector envs (SAME_STEP autoreset) hand a finished env's step `info` over as
`info["final_info"]` and report the reset's in its place, so one vector step's time for that env
is the sum of the two; `env_part_seconds` adds them up.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np

SIM_SECONDS = "sim_seconds"
WORKER_SECONDS = "worker_seconds"


class StepSeconds(gym.Wrapper):
    """`info[key]`: the seconds the wrapped env's `step` or `reset` took; nothing else changes."""

    def __init__(self, env: gym.Env, key: str) -> None:
        super().__init__(env)
        self.key = key

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        t0 = time.perf_counter()
        obs, info = self.env.reset(**kwargs)
        return obs, {**info, self.key: time.perf_counter() - t0}

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        t0 = time.perf_counter()
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, self.key: time.perf_counter() - t0}


def env_part_seconds(info: dict[str, Any], key: str) -> float:
    """Seconds under `key` summed over the environments of one vector step's `info` (a
    finished env's step and its reset both count)."""
    total = 0.0
    for part in (info, info.get("final_info") or {}):
        if key in part:
            values = np.asarray(part[key], dtype=np.float64)
            mask = np.asarray(part.get(f"_{key}", np.ones(len(values), bool)), dtype=bool)
            total += float(values[mask].sum())
    return total
