"""Procedural houses: `generate_house(seed)` and the types it returns.

`types` (rectangles, primitives, objects, doors, rooms, the house; constants), `furniture` (one
builder per category and distractor), `layout` (rooms by binary space partition, doors, walls,
furniture placement following room priors). Frame: world x east, y north, z up, metres.
"""

from xgx.envs.objectnav.house.furniture import FURNITURE
from xgx.envs.objectnav.house.layout import generate_house, wall_parts
from xgx.envs.objectnav.house.types import (
    GENERATOR_VERSION,
    ROOM_KINDS,
    WALL_HALF_THICKNESS_M,
    WALL_HEIGHT_M,
    Door,
    House,
    HouseObject,
    Part,
    Rect,
    Room,
    scene_id,
)

__all__ = [
    "FURNITURE",
    "GENERATOR_VERSION",
    "ROOM_KINDS",
    "WALL_HALF_THICKNESS_M",
    "WALL_HEIGHT_M",
    "Door",
    "House",
    "HouseObject",
    "Part",
    "Rect",
    "Room",
    "generate_house",
    "scene_id",
    "wall_parts",
]
