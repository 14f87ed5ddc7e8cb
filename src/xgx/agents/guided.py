"""The switch and the exploit module inside an environment worker, for XGX rollouts.

`GuidedObjectNav` wraps an `ObjectNavEnv`: after every reset and step it runs the composite
agent's `propose` on the new observation (the phase switch on the goal mask, and in the exploit
phase the exploit module) and adds its answer to the observation as `exploit_action` (int64, -1
when the explorer should act: explore phase or a planner fallback). The trainer samples the
policy's action, executes `exploit_action` where it is >= 0 (a teacher step), and the wrapper
tells the agent which action was executed (tilt tracking). Running the geometry in the workers
spreads it over the cores with the rendering. `semantic` is used here and not sent to the learner.
`exploit_camera` (e.g. '128' under a '64x64' env camera rendered at the policy's input
resolution) gives the exploit module frames of that camera, rendered on exploit-phase steps only
(`xgx.agents.composite.FinerView`): last-mile SPL at 64x64 is two points below 128x128
(results/objectnav/README.md).

At episode end `info` holds flat scalars for logging: `ep_success`, `ep_spl`, `ep_soft_spl`,
`ep_steps`, `ep_exploit_steps`, `ep_fallback_steps`, `ep_switched`, `ep_coverage`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from xgx.agents.composite import (
    CompositeAgent,
    NullExplorer,
    camera_of,
    finer_view,
    task_of,
    tilt_of,
)
from xgx.exploit.module import ExploitConfig
from xgx.exploit.switch import SwitchConfig
from xgx.task.camera import Camera

NO_ACTION = -1


class GuidedObjectNav(gym.Wrapper):
    """See the module docstring. `propose=False` (plain PPO) skips the geometry entirely."""

    def __init__(
        self,
        env: gym.Env,
        propose: bool = True,
        switch: SwitchConfig | None = None,
        exploit: ExploitConfig | None = None,
        keep_semantic: bool = False,
        exploit_camera: str | Camera | None = None,
    ) -> None:
        super().__init__(env)
        self.propose = propose
        self.keep_semantic = keep_semantic
        self.agent = CompositeAgent(
            NullExplorer(),
            camera_of(env),
            switch or SwitchConfig(),
            exploit or ExploitConfig(),
            tilt=tilt_of(env),
            task=task_of(env),
            exploit_view=finer_view(env, exploit_camera),
        )
        spaces = dict(env.observation_space.spaces)  # type: ignore[attr-defined]
        if not keep_semantic:
            spaces.pop("semantic", None)
        spaces["exploit_action"] = gym.spaces.Box(-1, 5, (), np.int64)
        self.observation_space = gym.spaces.Dict(spaces)

    def _with_proposal(self, obs: dict[str, Any]) -> dict[str, Any]:
        action = self.agent.propose(obs) if self.propose else None
        out = {k: v for k, v in obs.items() if self.keep_semantic or k != "semantic"}
        out["exploit_action"] = np.int64(NO_ACTION if action is None else action)
        return out

    def reset(self, **kwargs: Any) -> tuple[dict[str, Any], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.agent.reset()
        return self._with_proposal(obs), info

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        a = int(action)
        self.agent.executed(a)
        obs, reward, terminated, truncated, info = self.env.step(a)
        if terminated or truncated:
            m = info.get("metrics", {})
            phases = self.agent.log.phases
            info = {
                **{k: v for k, v in info.items() if k != "metrics"},
                "ep_success": float(m.get("success", 0.0)),
                "ep_spl": float(m.get("spl", 0.0)),
                "ep_soft_spl": float(m.get("soft_spl", 0.0)),
                "ep_steps": float(m.get("num_steps", len(phases))),
                "ep_coverage": float(m.get("coverage", float("nan"))),
                "ep_exploit_steps": float(phases.count("exploit")),
                "ep_fallback_steps": float(phases.count("fallback")),
                "ep_switched": float("exploit" in phases or "fallback" in phases),
            }
            # the observation after the last step is not proposed on: the episode is over
            out = {k: v for k, v in obs.items() if self.keep_semantic or k != "semantic"}
            out["exploit_action"] = np.int64(NO_ACTION)
            return out, float(reward), terminated, truncated, info
        info = {k: v for k, v in info.items() if k != "metrics"}
        return self._with_proposal(obs), float(reward), terminated, truncated, info
