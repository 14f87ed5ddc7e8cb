"""The MiniGrid BFS exploit planner on hand-made egocentric views and in real episodes."""

from __future__ import annotations

import numpy as np
import pytest
from minigrid.core.constants import OBJECT_TO_IDX
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Goal, Lava, Wall
from minigrid.minigrid_env import MiniGridEnv

from xgx.envs.minigrid import make_env
from xgx.exploit import grid_bfs
from xgx.exploit.grid_bfs import FORWARD, LEFT, RIGHT, plan_action


def view(rows: list[str]) -> np.ndarray:
    """Build a (7, 7, 3) view from 7 strings of 7 chars, row = y (top is far), col = x."""
    code = {"#": 2, ".": 1, "G": 8, "L": 9, "?": 0}  # MiniGrid object ids
    img = np.zeros((7, 7, 3), dtype=np.uint8)
    for y, row in enumerate(rows):
        for x, ch in enumerate(row):
            img[x, y, 0] = code[ch]
    return img


class LayoutEnv(MiniGridEnv):
    """A hand-made MiniGrid: '#' wall, 'L' lava, 'G' goal, '>' 'v' '<' '^' the agent."""

    def __init__(self, layout: list[str]) -> None:
        self.layout = layout
        super().__init__(
            mission_space=MissionSpace(mission_func=lambda: "reach the goal"),
            width=len(layout[0]),
            height=len(layout),
            max_steps=100,
            see_through_walls=False,
        )

    def _gen_grid(self, width: int, height: int) -> None:
        self.grid = Grid(width, height)
        for y, row in enumerate(self.layout):
            for x, ch in enumerate(row):
                if ch == "#":
                    self.grid.set(x, y, Wall())
                elif ch == "L":
                    self.grid.set(x, y, Lava())
                elif ch == "G":
                    self.grid.set(x, y, Goal())
                elif ch in ">v<^":
                    self.agent_pos = (x, y)
                    self.agent_dir = ">v<^".index(ch)


def drive(layout: list[str], max_steps: int = 40) -> tuple[list[tuple[int, int]], float]:
    """Let the planner act alone; return the visited cells and the final reward."""
    env = LayoutEnv(layout)
    obs, _ = env.reset(seed=0)
    path = [tuple(int(v) for v in env.agent_pos)]
    for _ in range(max_steps):
        action = plan_action(obs["image"])
        assert action is not None, "the goal is in view, the planner must act"
        obs, reward, terminated, _, _ = env.step(action)
        pos = tuple(int(v) for v in env.agent_pos)
        if pos != path[-1]:
            path.append(pos)
        if terminated:
            return path, float(reward)
    return path, 0.0


def test_constants_match_minigrid() -> None:
    for name, value in [
        ("unseen", grid_bfs.UNSEEN),
        ("empty", grid_bfs.EMPTY),
        ("wall", grid_bfs.WALL),
        ("floor", grid_bfs.FLOOR),
        ("door", grid_bfs.DOOR),
        ("goal", grid_bfs.GOAL),
        ("lava", grid_bfs.LAVA),
    ]:
        assert OBJECT_TO_IDX[name] == value


def test_no_goal_in_view_gives_none() -> None:
    assert plan_action(view(["......."] * 7)) is None


def test_goal_straight_ahead_goes_forward() -> None:
    img = view(["...G...", ".......", ".......", ".......", ".......", ".......", "......."])
    assert plan_action(img) == FORWARD


def test_goal_to_the_right_turns_right() -> None:
    img = view([".......", ".......", ".......", ".......", ".......", ".......", "......G"])
    assert plan_action(img) == RIGHT
    img = view([".......", ".......", ".......", ".......", ".......", ".......", "G......"])
    assert plan_action(img) == LEFT


def test_reaches_visible_goal_by_a_shortest_path() -> None:
    layout = [
        "#######",
        "#>...G#",
        "#.....#",
        "#######",
    ]
    path, reward = drive(layout)
    assert path[-1] == (5, 1)
    assert len(path) == 5  # four forward moves, no detour
    assert reward > 0


def test_walks_a_lava_corridor_without_entering_lava() -> None:
    corridor = [
        "#########",
        "#...G...#",
        "#..L.L..#",
        "#..L.L..#",
        "#..L.L..#",
        "#...^...#",
        "#########",
    ]
    path, reward = drive(corridor)
    assert reward > 0 and path[-1] == (4, 1)
    assert all(corridor[y][x] != "L" for x, y in path)
    assert len(path) - 1 == 4


def test_detour_keeps_shortest_route() -> None:
    layout = [
        "#########",
        "#....LG.#",
        "#....L..#",
        "#....L..#",
        "#.......#",
        "#...^...#",
        "#########",
    ]
    path, reward = drive(layout)
    assert reward > 0 and path[-1] == (6, 1)
    assert all(layout[y][x] != "L" for x, y in path)
    assert len(path) - 1 == 6  # 1 up, 2 right, 3 up (or any order of equal length)


def test_goal_behind_lava_or_unseen_gives_none() -> None:
    walled = view(["...G...", ".......", "LLLLLLL", ".......", ".......", ".......", "......."])
    assert plan_action(walled) is None
    hidden = view(["...G...", ".......", "???????", ".......", ".......", ".......", "......."])
    assert plan_action(hidden) is None


@pytest.mark.parametrize("name", ["lava", "fourrooms", "empty"])
def test_planner_in_real_episodes_never_enters_lava(name: str) -> None:
    """Random walk until the goal comes into view, then the planner while it has a plan: it never
    steps into lava or a wall. In Empty (no obstacles, see-through walls) it always reaches the
    goal; elsewhere a detour can turn the goal out of view, and then the explorer acts again
    (the paper's module acts only while the goal is in view)."""
    env = make_env(name)
    rng = np.random.default_rng(0)
    planned = reached = 0
    for episode in range(40):
        obs, _ = env.reset(seed=episode)
        action = None
        for _ in range(300):
            action = plan_action(obs["image"])
            if action is not None:
                break
            obs, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
            if terminated or truncated:
                break
        if action is None:
            continue
        planned += 1
        while action is not None:
            if action == FORWARD:
                ahead = obs["image"][3, 5, 0]
                assert ahead not in (grid_bfs.LAVA, grid_bfs.WALL)
            obs, reward, terminated, truncated, _ = env.step(action)
            if terminated:
                assert reward > 0, "the planner stepped into lava"
                reached += 1
                break
            if truncated:
                break
            action = plan_action(obs["image"])
    assert planned >= 5
    assert reached > 0
    if name == "empty":
        assert reached == planned
