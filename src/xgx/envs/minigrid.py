"""MiniGrid adapter: the paper's three 2D diagnostic tasks behind the vector API.

Observation: a dict with one key, `image`, uint8 (7, 7, 3), MiniGrid's egocentric view indexed
[x, y, channel] with the agent at (3, 6) facing -y (channel 0 object type, 1 colour, 2 state).
The mission string is dropped: it is constant within each task.

Actions: by default the three navigation actions, left=0, right=1, forward=2 (MiniGrid's own
ids, so the exploit planner's actions need no mapping). pickup/drop/toggle/done do nothing
useful in these tasks; `full_action_space=True` keeps all seven for both algorithms.

Speed: MiniGrid builds each view in pure Python (slice, rotate, visibility, encode: ~75% of a
step). `FastEgocentricView` computes the identical array with numpy from the full grid encoded once
per episode; it is valid while the grid cannot change, i.e. with the navigation actions, and a
test checks it against MiniGrid's own `gen_obs` on random trajectories.

Reward: MiniGrid's own, 1 - 0.9 * step_count / max_steps on reaching the goal, else 0.
Termination: reaching the goal or stepping into lava; truncation at max_steps.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import minigrid  # noqa: F401  (registers the MiniGrid-* ids)
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

ENV_ALIASES = {
    "empty": "MiniGrid-Empty-16x16-v0",
    "fourrooms": "MiniGrid-FourRooms-v0",
    "lava": "MiniGrid-LavaCrossingS9N1-v0",
}
NAV_ACTIONS = 3


def resolve_env_id(name: str) -> str:
    """`empty`, `fourrooms`, `lava` or any registered MiniGrid id -> the Gymnasium id."""
    env_id = ENV_ALIASES.get(name, name)
    if env_id not in gym.registry:
        known = ", ".join(sorted(ENV_ALIASES))
        raise ValueError(f"unknown MiniGrid env {name!r}: use one of {known} or a MiniGrid-* id")
    return env_id


class ImageOnly(gym.ObservationWrapper):
    """Keep only MiniGrid's `image` view, as a one-key dict."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        assert isinstance(env.observation_space, gym.spaces.Dict)
        self.observation_space = gym.spaces.Dict({"image": env.observation_space["image"]})

    def observation(self, observation: dict[str, Any]) -> dict[str, np.ndarray]:
        return {"image": observation["image"]}


class NavigationActions(gym.ActionWrapper):
    """Restrict the action space to left, right, forward (MiniGrid ids 0, 1, 2)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.Discrete(NAV_ACTIONS)

    def action(self, action: Any) -> int:
        return int(action)


_WALL = (2, 5, 0)  # Wall().encode(): type wall, colour grey, state 0
_EMPTY = (1, 0, 0)


class FastEgocentricView(gym.Wrapper):
    """Replace MiniGrid's `gen_obs` with a numpy version giving the identical observation.

    The full grid is encoded once at reset (with an opaque mask of the cells that block sight,
    `see_behind() == False`) and padded with walls; each view is then a slice, a rotation and the
    visibility sweep of `Grid.process_vis`. Only valid while the grid is static (navigation
    actions: no pickup, drop or toggle).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        base: Any = env.unwrapped  # a MiniGridEnv
        self._base = base
        self._pad = int(base.agent_view_size)
        self._encoded = np.zeros((1, 1, 3), dtype=np.uint8)
        self._opaque = np.zeros((1, 1), dtype=bool)
        base.gen_obs = self._gen_obs

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        base = self._base
        real_gen_obs = type(base).gen_obs
        base.gen_obs = lambda: real_gen_obs(base)
        try:
            obs, info = self.env.reset(**kwargs)
        finally:
            base.gen_obs = self._gen_obs
        self._encode_grid()
        return obs, info

    def _encode_grid(self) -> None:
        grid = self._base.grid
        pad = self._pad
        full = grid.encode()
        opaque = np.array(
            [[c is not None and not c.see_behind() for c in col] for col in _columns(grid)]
        )
        self._encoded = np.empty((grid.width + 2 * pad, grid.height + 2 * pad, 3), dtype=np.uint8)
        self._encoded[:] = _WALL
        self._encoded[pad:-pad, pad:-pad] = full
        self._opaque = np.ones(self._encoded.shape[:2], dtype=bool)
        self._opaque[pad:-pad, pad:-pad] = opaque

    def _gen_obs(self) -> dict[str, Any]:
        base = self._base
        size = self._pad
        top_x, top_y, _, _ = base.get_view_exts(size)
        x0, y0 = top_x + self._pad, top_y + self._pad
        view = self._encoded[x0 : x0 + size, y0 : y0 + size]
        opaque = self._opaque[x0 : x0 + size, y0 : y0 + size]
        turns = int(base.agent_dir) + 1
        # Grid.rotate_left: new[j, n - 1 - i] = old[i, j], i.e. numpy's clockwise rot90
        view = np.rot90(view, k=-turns, axes=(0, 1))
        opaque = np.rot90(opaque, k=-turns, axes=(0, 1))
        if base.see_through_walls:
            mask = np.ones((size, size), dtype=bool)
        else:
            mask = _visibility(opaque.tolist(), size)
        image = np.where(mask[..., None], view, 0).astype(np.uint8)
        image[size // 2, size - 1] = _EMPTY
        return {"image": image, "direction": base.agent_dir, "mission": base.mission}


def _columns(grid: Any) -> list[list[Any]]:
    return [[grid.get(i, j) for j in range(grid.height)] for i in range(grid.width)]


def _visibility(opaque: list[list[bool]], size: int) -> np.ndarray:
    """`Grid.process_vis` on an opaque mask indexed [x][y], agent at (size // 2, size - 1)."""
    mask = [[False] * size for _ in range(size)]
    mask[size // 2][size - 1] = True
    for j in reversed(range(size)):
        for i in range(size - 1):
            if not mask[i][j] or opaque[i][j]:
                continue
            mask[i + 1][j] = True
            if j > 0:
                mask[i + 1][j - 1] = True
                mask[i][j - 1] = True
        for i in reversed(range(1, size)):
            if not mask[i][j] or opaque[i][j]:
                continue
            mask[i - 1][j] = True
            if j > 0:
                mask[i - 1][j - 1] = True
                mask[i][j - 1] = True
    return np.array(mask, dtype=bool)


def make_env(name: str, full_action_space: bool = False) -> gym.Env:
    """One MiniGrid env with the adapter's observation and action spaces.

    With the navigation actions the grid is static and the fast view is used.
    """
    env: gym.Env = gym.make(resolve_env_id(name), disable_env_checker=True)
    if not full_action_space:
        env = NavigationActions(FastEgocentricView(env))
    return ImageOnly(env)


def make_vector_env(name: str, num_envs: int, full_action_space: bool = False) -> SyncVectorEnv:
    """`num_envs` copies, auto-reset in the same step: the final observation of an episode is in
    `info["final_obs"]` (needed to bootstrap on truncation)."""
    return SyncVectorEnv(
        [lambda: make_env(name, full_action_space) for _ in range(num_envs)],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
