"""The ObjectNav task contract, simulator-free: vocabulary and limits (`spec`), the camera's
intrinsics and named cameras (`camera`), and the navigation metrics (`metrics`).

This is the bottom layer: it imports nothing else of xgx, and every other layer may import it.
"""

from xgx.task.spec import (
    ACTION_NAMES,
    AGENT_RADIUS_M,
    CATEGORIES,
    CATEGORY_ID,
    LOOK_DOWN,
    LOOK_UP,
    MAX_STEPS,
    MOVE_FORWARD,
    NUM_ACTIONS,
    NUM_CATEGORIES,
    STOP,
    SUCCESS_DISTANCE_M,
    TURN_LEFT,
    TURN_RIGHT,
    VIEW_POINT_RADIUS_M,
    Motion,
    TaskSpec,
    wrap_angle,
)

__all__ = [
    "ACTION_NAMES",
    "AGENT_RADIUS_M",
    "CATEGORIES",
    "CATEGORY_ID",
    "LOOK_DOWN",
    "LOOK_UP",
    "MAX_STEPS",
    "MOVE_FORWARD",
    "NUM_ACTIONS",
    "NUM_CATEGORIES",
    "STOP",
    "SUCCESS_DISTANCE_M",
    "TURN_LEFT",
    "TURN_RIGHT",
    "VIEW_POINT_RADIUS_M",
    "Motion",
    "TaskSpec",
    "wrap_angle",
]
