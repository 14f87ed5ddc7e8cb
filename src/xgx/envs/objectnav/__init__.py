"""3D ObjectNav on procedurally generated houses rendered by MuJoCo (Habitat's contract).

Modules: `house` (generator), `render` (MuJoCo scene and camera), `navigation` (grid, fast
marching, kinematics), `scene` (house + grid + goal fields), `dataset` (episodes), `env` (the
Gymnasium task registered as `xgx/ObjectNav-v0`), `view` and `bench` (commands).
"""

from __future__ import annotations

import gymnasium as gym

from xgx.task.spec import CATEGORIES, CATEGORY_ID

ENV_ID = "xgx/ObjectNav-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID, entry_point="xgx.envs.objectnav.env:ObjectNavEnv", disable_env_checker=True
    )

__all__ = ["CATEGORIES", "CATEGORY_ID", "ENV_ID"]
