"""House data types and constants: rectangles, primitives (`Part`), objects, doors, rooms.

Frame and units: world x east, y north, z up, metres; the house occupies [0, width] x [0, depth]
with the floor at z = 0. Objects are rotated by multiples of 90 degrees, so every footprint is an
axis-aligned rectangle; footprints are what the navigation grid treats as obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from xgx.task.spec import CATEGORIES, CATEGORY_ID

ROOM_KINDS: tuple[str, ...] = ("living_room", "bedroom", "bathroom", "kitchen", "office", "hallway")

WALL_HEIGHT_M = 2.5
WALL_HALF_THICKNESS_M = 0.05  # each room owns a 5 cm slab on its side of a dividing line
DOOR_WIDTH_M = (0.9, 1.1)
DOOR_HEIGHT_M = 2.05
MIN_ROOM_SIDE_M = 2.4
GRID_SNAP_M = 0.05  # walls and doors on the navigation grid's lines
GENERATOR_VERSION = 6  # bump when the same seed starts giving a different house (names caches)

RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class Rect:
    """Axis-aligned rectangle [x0, x1] x [y0, y1] in metres."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.width * self.depth

    @property
    def center(self) -> tuple[float, float]:
        return (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))

    def expand(self, margin_m: float) -> Rect:
        return Rect(self.x0 - margin_m, self.y0 - margin_m, self.x1 + margin_m, self.y1 + margin_m)

    def intersects(self, other: Rect) -> bool:
        return (
            self.x0 < other.x1 and other.x0 < self.x1 and self.y0 < other.y1 and other.y0 < self.y1
        )

    def contains(self, other: Rect) -> bool:
        return (
            self.x0 <= other.x0
            and other.x1 <= self.x1
            and self.y0 <= other.y0
            and other.y1 <= self.y1
        )

    def distance_to(self, x: float, y: float) -> float:
        dx = max(self.x0 - x, 0.0, x - self.x1)
        dy = max(self.y0 - y, 0.0, y - self.y1)
        return math.hypot(dx, dy)


@dataclass(frozen=True)
class Part:
    """One MuJoCo primitive of an object or of the building shell.

    `kind` is "box", "cylinder", "sphere" or "ellipsoid"; `size` uses MuJoCo's half-size
    convention (box: half extents; cylinder: radius, half height; ellipsoid: semi-axes);
    `pos` is the centre in the world frame; `yaw_rad` rotates the part about +z.
    """

    kind: str
    pos: tuple[float, float, float]
    size: tuple[float, float, float]
    rgba: RGBA
    yaw_rad: float = 0.0

    @property
    def half_height_m(self) -> float:
        return {"cylinder": self.size[1], "sphere": self.size[0]}.get(self.kind, self.size[2])


@dataclass
class HouseObject:
    """A piece of furniture: a named object, optionally of an ObjectNav category."""

    object_id: int
    name: str
    category: str | None
    room: int
    footprint: Rect
    height_m: float
    parts: list[Part]
    obstacle: bool = True  # False for objects standing on another one (a tv on its cabinet)

    @property
    def category_id(self) -> int:
        return -1 if self.category is None else CATEGORY_ID[self.category]

    @property
    def position(self) -> tuple[float, float, float]:
        """Centre of the object's bounding box (metres)."""
        cx, cy = self.footprint.center
        z0 = min(p.pos[2] - p.half_height_m for p in self.parts)
        z1 = max(p.pos[2] + p.half_height_m for p in self.parts)
        return (cx, cy, 0.5 * (z0 + z1))


@dataclass(frozen=True)
class Door:
    """A doorway in the wall line `axis = coord` ("x": the line x = coord), spanning [lo, hi]."""

    axis: str
    coord: float
    lo: float
    hi: float
    rooms: tuple[int, int]

    @property
    def center(self) -> tuple[float, float]:
        mid = 0.5 * (self.lo + self.hi)
        return (self.coord, mid) if self.axis == "x" else (mid, self.coord)


@dataclass
class Room:
    index: int
    kind: str
    rect: Rect
    floor_rgba: RGBA
    wall_rgba: RGBA
    floor_material: str  # "wood", "tile" or "carpet"

    @property
    def interior(self) -> Rect:
        """The free floor inside the room's wall slabs."""
        return self.rect.expand(-WALL_HALF_THICKNESS_M)


@dataclass
class House:
    """A generated house: rooms, doors, wall slabs and furniture (see the module docstring)."""

    seed: int
    width_m: float
    depth_m: float
    rooms: list[Room]
    doors: list[Door]
    walls: list[Part]  # wall slabs, lintels and door frames (boxes, yaw 0)
    objects: list[HouseObject] = field(default_factory=list)

    @property
    def scene_id(self) -> str:
        return scene_id(self.seed)

    @property
    def bounds(self) -> Rect:
        return Rect(0.0, 0.0, self.width_m, self.depth_m)

    def wall_rects(self) -> list[Rect]:
        """Footprints of every wall part that reaches the floor (the lintels do not)."""
        return [_part_rect(p) for p in self.walls if p.pos[2] - p.size[2] < 0.01]

    def obstacle_rects(self) -> list[Rect]:
        return self.wall_rects() + [o.footprint for o in self.objects if o.obstacle]

    def objects_of(self, category: str) -> list[HouseObject]:
        if category not in CATEGORY_ID:
            raise ValueError(f"unknown object category {category!r}; expected one of {CATEGORIES}")
        return [o for o in self.objects if o.category == category]

    def categories_present(self) -> list[str]:
        return [c for c in CATEGORIES if any(o.category == c for o in self.objects)]


def scene_id(seed: int) -> str:
    return f"house_{seed:07d}"


def _part_rect(p: Part) -> Rect:
    hx, hy = p.size[0], p.size[1]
    if p.kind in ("cylinder", "sphere"):
        hy = hx
    if abs(math.sin(p.yaw_rad)) > 0.5:
        hx, hy = hy, hx
    return Rect(p.pos[0] - hx, p.pos[1] - hy, p.pos[0] + hx, p.pos[1] + hy)


# ----------------------------------------------------------------------------------------------
# palettes (shared across categories on purpose: shape, not colour, tells objects apart)
