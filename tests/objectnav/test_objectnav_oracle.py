"""The shortest-path oracle solves the task: success >= 0.99 and SPL >= 0.95 (grid-only rollouts).

Rendering is not needed to know where the oracle goes, so 200 validation episodes take seconds;
`xgx eval --agent shortest_path` checks the same through the rendered environment.
"""

from __future__ import annotations

import numpy as np
import pytest

from xgx.agents.shortest_path import oracle_poses
from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav.navigation import Pose
from xgx.envs.objectnav.scene import load_scene
from xgx.task import metrics
from xgx.task.spec import Motion


@pytest.mark.parametrize(
    "houses",
    [
        pytest.param(8, id="32-episodes"),
        pytest.param(50, id="200-episodes", marks=pytest.mark.slow),
    ],
)
def test_oracle_success_and_spl_on_val_episodes(houses: int) -> None:
    episodes, _ = ds.make_episodes("val", houses, 4, ds.SamplingRules())
    assert len(episodes) == 4 * houses
    successes, spls = [], []
    for e in episodes:
        scene = load_scene(e.scene_seed)
        field = scene.goal_field(e.object_category)
        start = Pose(e.start_position[0], e.start_position[1], e.start_yaw_rad)
        poses, stopped, length = oracle_poses(scene.grid, field, start, Motion(), 0.1, 500)
        success = stopped and scene.grid.sample(field, poses[-1][0], poses[-1][1]) <= 0.1
        successes.append(success)
        spls.append(metrics.spl(success, e.geodesic_distance, length))
    assert np.mean(successes) >= 0.99
    assert np.mean(spls) >= 0.95
