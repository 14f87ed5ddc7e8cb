"""Habitat's GPS and compass sensors from world poses, simulator-free (metres, radians).

World frame: x, y on the floor, z up, right-handed; yaw counter-clockwise from +x (a ROS `odom`
or `map` frame, REP 103). A pose is (x_m, y_m, yaw_rad). The GPS is the agent's displacement
since the episode start expressed in the start frame as [forward, right] (metres); the compass is
the heading change since the start (radians, positive = turned left, wrapped to [-pi, pi)). The
environment reports its observations with these functions and `xgx.runtime.Navigator` turns a
robot's poses into the same sensors with them, so both agree to the bit.

The episode frame the exploit module maps in (`xgx.exploit.camera`) is the start frame with
axes [forward, left]: the agent stands at (gps[0], -gps[1]) in it; `episode_to_world` takes its
points back to the world frame.
"""

from __future__ import annotations

import math

import numpy as np

from xgx.task.spec import wrap_angle

PoseXYYaw = tuple[float, float, float]
"""(x_m, y_m, yaw_rad) in the world frame"""


def gps_compass(start: PoseXYYaw, pose: PoseXYYaw) -> tuple[np.ndarray, np.ndarray]:
    """`gps` float32 (2,) [forward, right] and `compass` float32 (1,) of `pose` relative to the
    episode's `start` pose."""
    dx, dy = pose[0] - start[0], pose[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    gps = np.array([dx * c + dy * s, dx * s - dy * c], np.float32)
    return gps, np.array([wrap_angle(pose[2] - start[2])], np.float32)


def episode_to_world(start: PoseXYYaw, xy: np.ndarray) -> np.ndarray:
    """(..., 2) episode-frame points [forward, left] of the start frame -> world [x, y]."""
    p = np.asarray(xy, np.float64)
    c, s = math.cos(start[2]), math.sin(start[2])
    x = start[0] + c * p[..., 0] - s * p[..., 1]
    y = start[1] + s * p[..., 0] + c * p[..., 1]
    return np.stack([x, y], axis=-1)
