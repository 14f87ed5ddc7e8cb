"""Habitat's GPS + compass from world poses (`xgx.task.pose`), against hand-computed values."""

from __future__ import annotations

import math

import numpy as np

from xgx.exploit.camera import agent_pose
from xgx.task.pose import episode_to_world, gps_compass

START = (1.0, 2.0, math.pi / 2)  # facing +y (north)


def test_gps_is_forward_right_in_the_start_frame_and_compass_turns_left() -> None:
    gps, compass = gps_compass(START, (1.0, 3.0, math.pi / 2))  # 1 m ahead
    np.testing.assert_allclose(gps, [1.0, 0.0], atol=1e-6)
    gps, compass = gps_compass(START, (2.0, 2.0, math.pi))  # 1 m to the right (east), turned left
    np.testing.assert_allclose(gps, [0.0, 1.0], atol=1e-6)
    assert compass.dtype == np.float32 and compass.shape == (1,)
    assert math.isclose(float(compass[0]), math.pi / 2, abs_tol=1e-6)
    _, compass = gps_compass(START, (1.0, 2.0, -math.pi / 2))  # turned around: wrapped to -pi
    assert math.isclose(float(compass[0]), -math.pi, abs_tol=1e-6)


def test_episode_frame_points_go_back_to_the_world() -> None:
    pose = (-0.5, 4.0, 0.3)
    gps, compass = gps_compass(START, pose)
    x, y, heading = agent_pose(gps, compass)  # the exploit module's episode frame
    np.testing.assert_allclose(episode_to_world(START, np.array([x, y])), pose[:2], atol=1e-5)
    assert math.isclose(heading, 0.3 - math.pi / 2, abs_tol=1e-6)
