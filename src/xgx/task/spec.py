"""The ObjectNav task's vocabulary, once: categories, action ids, motion, agent, limits.

Simulator-free (standard library only), so every layer imports it: the environment that enacts
the task, the exploitation module and the phase switch that must move and stop the way the
environment does, the policy's heads and embeddings, the evaluation's failure rules.
Values follow Habitat's ObjectNav challenge (DESIGN sections 2-3). Units: metres, radians.

Consumers that run inside an environment read the environment's own `TaskSpec`
(`env.unwrapped.task`), not these defaults, so a changed motion or limit reaches them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

CATEGORIES: tuple[str, ...] = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")
"""ObjectNav goal categories in HM3D's order; a category's id is its index."""
CATEGORY_ID: dict[str, int] = {name: i for i, name in enumerate(CATEGORIES)}
NUM_CATEGORIES = len(CATEGORIES)

STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, LOOK_UP, LOOK_DOWN = range(6)
ACTION_NAMES: tuple[str, ...] = (
    "stop",
    "move_forward",
    "turn_left",
    "turn_right",
    "look_up",
    "look_down",
)
"""Habitat's discrete action ids: the index of each name."""
NUM_ACTIONS = len(ACTION_NAMES)

AGENT_RADIUS_M = 0.18
"""radius of the agent's cylinder (Habitat's ObjectNav agent)"""
MAX_STEPS = 500
"""actions per episode before it is truncated"""
SUCCESS_DISTANCE_M = 0.1
"""STOP succeeds within this geodesic distance of a goal view point"""
VIEW_POINT_RADIUS_M = 1.0
"""view points: navigable cells within this distance of a goal object's footprint"""


def wrap_angle(a: float) -> float:
    """Wrap an angle (radians) to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class Motion:
    """Discrete action parameters (Habitat ObjectNav values)."""

    forward_m: float = 0.25
    """distance of move_forward (metres)"""
    turn_rad: float = math.radians(30.0)
    """angle of turn_left / turn_right (radians)"""
    tilt_step_rad: float = math.radians(30.0)
    """angle of look_up / look_down (radians)"""
    max_tilt_rad: float = math.radians(60.0)
    """look_up / look_down saturate at +-this angle"""
    sliding: bool = False
    """slide along obstacles on collision instead of stopping (the authors' comparison differs)"""


@dataclass(frozen=True)
class TaskSpec:
    """What an agent must know of the task it acts in: how it moves, its size, its limits."""

    motion: Motion = field(default_factory=Motion)
    agent_radius_m: float = AGENT_RADIUS_M
    max_steps: int = MAX_STEPS
    success_distance_m: float = SUCCESS_DISTANCE_M
    view_point_radius_m: float = VIEW_POINT_RADIUS_M
    categories: tuple[str, ...] = CATEGORIES
