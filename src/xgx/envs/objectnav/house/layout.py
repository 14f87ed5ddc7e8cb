"""Procedural single-floor houses for 3D ObjectNav, deterministic from an integer seed.

A house is a rectangle split by binary space partition into 3-8 rooms of typed function
(bedroom, bathroom, living room, kitchen, office, hallway). Every split gets a doorway between the
two sides, so the room graph is a spanning tree (every room reachable); a few extra doors add
loops. Furniture follows room priors (beds in bedrooms, toilets in bathrooms, sofa and tv in living
rooms, chairs and plants anywhere) plus distractors (tables, cabinets, shelves, counters). Every
object is built from several MuJoCo primitives, so it is recognisable by shape; colours are drawn
from palettes shared across categories, so no category has a unique colour.

Frame and units: world x east, y north, z up, metres; the house occupies [0, width] x [0, depth]
with the floor at z = 0. Yaw angles are radians, counter-clockwise about +z from +x. Objects are
rotated by multiples of 90 degrees, so every footprint is an axis-aligned rectangle; footprints
are what the navigation grid treats as obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from xgx.envs.objectnav.house.furniture import FLOORS, FURNITURE, PAINTS, WOODS, pick
from xgx.envs.objectnav.house.types import (
    DOOR_HEIGHT_M,
    DOOR_WIDTH_M,
    GRID_SNAP_M,
    MIN_ROOM_SIDE_M,
    RGBA,
    WALL_HALF_THICKNESS_M,
    WALL_HEIGHT_M,
    Door,
    House,
    HouseObject,
    Part,
    Rect,
    Room,
)


def _snap(v: float) -> float:
    return round(round(v / GRID_SNAP_M) * GRID_SNAP_M, 4)


def _split_rooms(
    rng: np.random.Generator, bounds: Rect, n_rooms: int
) -> tuple[list[Rect], list[tuple[str, float, float, float]]]:
    """Binary space partition; returns room rects and one doorway (axis, coord, lo, hi) per split."""
    rooms: list[Rect] = [bounds]
    doors: list[tuple[str, float, float, float]] = []
    while len(rooms) < n_rooms:
        order = sorted(range(len(rooms)), key=lambda i: -rooms[i].area)
        for i in order:
            r = rooms[i]
            split = _try_split(rng, r, doors)
            if split is not None:
                a, b, door = split
                rooms[i : i + 1] = [a, b]
                doors.append(door)
                break
        else:
            break  # nothing can be split further
    return rooms, doors


def _try_split(
    rng: np.random.Generator, r: Rect, doors: list[tuple[str, float, float, float]]
) -> tuple[Rect, Rect, tuple[str, float, float, float]] | None:
    along_x = r.width >= r.depth  # split the longer side: a vertical line x = c
    length = r.width if along_x else r.depth
    if length < 2 * MIN_ROOM_SIDE_M:
        along_x = not along_x
        length = r.width if along_x else r.depth
        if length < 2 * MIN_ROOM_SIDE_M:
            return None
    lo = (r.x0 if along_x else r.y0) + MIN_ROOM_SIDE_M
    hi = (r.x1 if along_x else r.y1) - MIN_ROOM_SIDE_M
    for _ in range(20):
        c = _snap(float(rng.uniform(lo, hi)))
        # a new wall must not cut an existing doorway on the edges it ends on
        blocked = any(
            d_axis != ("x" if along_x else "y") and d_lo - 0.5 < c < d_hi + 0.5
            for d_axis, coord, d_lo, d_hi in doors
            if (
                (along_x and coord in (r.y0, r.y1) and r.x0 <= d_lo <= r.x1)
                or (not along_x and coord in (r.x0, r.x1) and r.y0 <= d_lo <= r.y1)
            )
        )
        if blocked:
            continue
        a = Rect(r.x0, r.y0, c, r.y1) if along_x else Rect(r.x0, r.y0, r.x1, c)
        b = Rect(c, r.y0, r.x1, r.y1) if along_x else Rect(r.x0, c, r.x1, r.y1)
        span0, span1 = (r.y0, r.y1) if along_x else (r.x0, r.x1)
        width = _snap(float(rng.uniform(*DOOR_WIDTH_M)))
        start = _snap(float(rng.uniform(span0 + 0.35, span1 - 0.35 - width)))
        return a, b, ("x" if along_x else "y", c, start, start + width)
    return None


def _room_of_door(
    rects: list[Rect], axis: str, coord: float, lo: float, hi: float
) -> tuple[int, int]:
    mid = 0.5 * (lo + hi)
    found: list[int] = []
    for i, r in enumerate(rects):
        if axis == "x" and r.y0 <= mid <= r.y1 and coord in (r.x0, r.x1):
            found.append(i)
        if axis == "y" and r.x0 <= mid <= r.x1 and coord in (r.y0, r.y1):
            found.append(i)
    if len(found) != 2:
        raise RuntimeError(f"door at {axis}={coord} [{lo}, {hi}] touches rooms {found}")
    return (found[0], found[1])


def shared_wall(a: Rect, b: Rect) -> tuple[str, float, float, float] | None:
    """The wall line two rooms share, as (axis, coord, lo, hi), or None if they do not touch."""
    if a.x1 == b.x0 or a.x0 == b.x1:
        return ("x", a.x1 if a.x1 == b.x0 else a.x0, max(a.y0, b.y0), min(a.y1, b.y1))
    if a.y1 == b.y0 or a.y0 == b.y1:
        return ("y", a.y1 if a.y1 == b.y0 else a.y0, max(a.x0, b.x0), min(a.x1, b.x1))
    return None


def _extra_doors(
    rng: np.random.Generator, rects: list[Rect], doors: list[Door], p_extra: float
) -> list[Door]:
    """A second doorway between some neighbouring rooms not yet connected directly (loops)."""
    pairs = {tuple(sorted(d.rooms)) for d in doors}
    extra: list[Door] = []
    for i, a in enumerate(rects):
        for j in range(i + 1, len(rects)):
            wall = shared_wall(a, rects[j])
            if (i, j) in pairs or rng.random() > p_extra or wall is None:
                continue
            axis, coord, s0, s1 = wall
            if s1 - s0 >= 2.0:
                width = _snap(float(rng.uniform(*DOOR_WIDTH_M)))
                start = _snap(float(rng.uniform(s0 + 0.4, s1 - 0.4 - width)))
                extra.append(Door(axis, coord, start, start + width, (i, j)))
    return extra


def _assign_kinds(rng: np.random.Generator, rects: list[Rect]) -> list[str]:
    n = len(rects)
    order = sorted(range(n), key=lambda i: -rects[i].area)
    kinds = [""] * n
    kinds[order[0]] = "living_room"
    kinds[order[-1]] = "bathroom"
    rest = order[1:-1]
    for i in rest:
        r = rects[i]
        if max(r.width, r.depth) / min(r.width, r.depth) > 2.2 and min(r.width, r.depth) < 2.8:
            kinds[i] = "hallway"
    pool = ["bedroom"] + [str(k) for k in rng.permutation(["kitchen", "office", "bedroom"])]
    pool += ["bathroom", "office", "bedroom", "kitchen"]
    for i in rest:
        if not kinds[i]:
            kinds[i] = pool.pop(0)
    return kinds


def wall_parts(rooms: list[Room], doors: list[Door], frame_rgba: RGBA) -> list[Part]:
    """Each room's 5 cm slabs along its four sides, with doorway gaps, lintels and frames."""
    t = WALL_HALF_THICKNESS_M
    h = WALL_HEIGHT_M
    parts: list[Part] = []
    for room in rooms:
        r = room.rect
        # (axis of the wall line, coord, span lo, span hi, inward sign)
        sides = [
            ("x", r.x0, r.y0, r.y1, +1),
            ("x", r.x1, r.y0, r.y1, -1),
            ("y", r.y0, r.x0, r.x1, +1),
            ("y", r.y1, r.x0, r.x1, -1),
        ]
        for axis, coord, s0, s1, sign in sides:
            gaps = sorted(
                (d.lo, d.hi)
                for d in doors
                if d.axis == axis and d.coord == coord and s0 <= d.lo <= s1
            )
            cursor = s0
            pieces = []
            for g0, g1 in gaps:
                pieces.append((cursor, g0, 0.0, h))
                pieces.append((g0, g1, DOOR_HEIGHT_M, h))  # lintel
                cursor = g1
            pieces.append((cursor, s1, 0.0, h))
            mid = coord + sign * t / 2
            for a, b, z0, z1 in pieces:
                if b - a < 1e-6:
                    continue
                c, half = 0.5 * (a + b), 0.5 * (b - a)
                pos = (mid, c, 0.5 * (z0 + z1)) if axis == "x" else (c, mid, 0.5 * (z0 + z1))
                size = (
                    (t / 2, half, 0.5 * (z1 - z0))
                    if axis == "x"
                    else (half, t / 2, 0.5 * (z1 - z0))
                )
                parts.append(Part("box", pos, size, room.wall_rgba))
    for d in doors:  # wooden frame: two jambs and a head, proud of the wall on both sides
        for z0, z1, a, b in (
            (0.0, DOOR_HEIGHT_M, d.lo, d.lo + 0.04),
            (0.0, DOOR_HEIGHT_M, d.hi - 0.04, d.hi),
            (DOOR_HEIGHT_M - 0.05, DOOR_HEIGHT_M, d.lo, d.hi),
        ):
            c, half = 0.5 * (a + b), 0.5 * (b - a)
            hz = 0.5 * (z1 - z0)
            if d.axis == "x":
                parts.append(Part("box", (d.coord, c, z0 + hz), (t + 0.01, half, hz), frame_rgba))
            else:
                parts.append(Part("box", (c, d.coord, z0 + hz), (half, t + 0.01, hz), frame_rgba))
    return parts


# ----------------------------------------------------------------------------------------------
# furniture placement


@dataclass
class _Placer:
    rng: np.random.Generator
    house: House
    keep_out: list[Rect]  # door clearances
    taken: list[Rect] = field(default_factory=list)

    def free(self, rect: Rect, room: Room) -> bool:
        if not room.interior.contains(rect):
            return False
        if any(rect.intersects(k) for k in self.keep_out):
            return False
        return not any(rect.intersects(t.expand(0.05)) for t in self.taken)

    def add(
        self,
        name: str,
        room: Room,
        x: float,
        y: float,
        facing: int,
        w: float,
        d: float,
        z: float = 0.0,
    ) -> HouseObject:
        """Add object `name` centred at (x, y); `facing` 0..3 = front towards +y, -x, -y, +x."""
        category, builder, _, _ = FURNITURE[name]
        local, height = builder(self.rng, w, d)
        yaw = facing * math.pi / 2
        c, s = math.cos(yaw), math.sin(yaw)
        parts = [
            Part(
                p.kind,
                (x + c * p.pos[0] - s * p.pos[1], y + s * p.pos[0] + c * p.pos[1], z + p.pos[2]),
                p.size,
                p.rgba,
                yaw,
            )
            for p in local
        ]
        fw, fd = (w, d) if facing % 2 == 0 else (d, w)
        rect = Rect(x - fw / 2, y - fd / 2, x + fw / 2, y + fd / 2)
        obj = HouseObject(
            len(self.house.objects), name, category, room.index, rect, z + height, parts, z == 0.0
        )
        self.house.objects.append(obj)
        if z == 0.0:
            self.taken.append(rect)
        return obj

    def size(self, name: str) -> tuple[float, float]:
        _, _, wr, dr = FURNITURE[name]
        return float(self.rng.uniform(*wr)), float(self.rng.uniform(*dr))

    def against_wall(self, name: str, room: Room, tries: int = 25) -> HouseObject | None:
        """Back to a random wall of `room`, front facing into the room."""
        w, d = self.size(name)
        inner = room.interior
        for _ in range(tries):
            side = int(
                self.rng.integers(4)
            )  # wall at -y, +x, +y, -x; facing 0, 1, 2, 3 points away
            gap = 0.02
            if side in (0, 2):
                if inner.width < w + 0.1:
                    continue
                x = float(self.rng.uniform(inner.x0 + w / 2 + 0.02, inner.x1 - w / 2 - 0.02))
                y = inner.y0 + d / 2 + gap if side == 0 else inner.y1 - d / 2 - gap
                facing = 0 if side == 0 else 2
                rect = Rect(x - w / 2, y - d / 2, x + w / 2, y + d / 2)
            else:
                if inner.depth < w + 0.1:
                    continue
                y = float(self.rng.uniform(inner.y0 + w / 2 + 0.02, inner.y1 - w / 2 - 0.02))
                x = inner.x1 - d / 2 - gap if side == 1 else inner.x0 + d / 2 + gap
                facing = 1 if side == 1 else 3
                rect = Rect(x - d / 2, y - w / 2, x + d / 2, y + w / 2)
            if self.free(rect, room):
                return self.add(name, room, x, y, facing, w, d)
        return None

    def in_corner(self, name: str, room: Room, tries: int = 8) -> HouseObject | None:
        w, d = self.size(name)
        inner = room.interior.expand(-0.03)
        for _ in range(tries):
            x = inner.x0 + w / 2 if self.rng.random() < 0.5 else inner.x1 - w / 2
            y = inner.y0 + d / 2 if self.rng.random() < 0.5 else inner.y1 - d / 2
            rect = Rect(x - w / 2, y - d / 2, x + w / 2, y + d / 2)
            if self.free(rect, room):
                return self.add(name, room, x, y, int(self.rng.integers(4)), w, d)
        return None

    def free_standing(
        self, name: str, room: Room, margin_m: float = 0.75, tries: int = 25
    ) -> HouseObject | None:
        w, d = self.size(name)
        inner = room.interior.expand(-margin_m)
        for _ in range(tries):
            facing = int(self.rng.integers(4))
            fw, fd = (w, d) if facing % 2 == 0 else (d, w)
            if inner.width < fw or inner.depth < fd:
                return None
            x = float(self.rng.uniform(inner.x0 + fw / 2, inner.x1 - fw / 2))
            y = float(self.rng.uniform(inner.y0 + fd / 2, inner.y1 - fd / 2))
            rect = Rect(x - fw / 2, y - fd / 2, x + fw / 2, y + fd / 2)
            if self.free(rect, room):
                return self.add(name, room, x, y, facing, w, d)
        return None

    def on_top(self, name: str, base: HouseObject) -> HouseObject:
        """Stand `name` (a tv or monitor) on `base`, facing the same way, set back from its front."""
        w, d = self.size(name)
        bw = base.footprint.width if base.parts[0].yaw_rad % math.pi < 0.1 else base.footprint.depth
        w = min(w, bw - 0.1)
        yaw = base.parts[0].yaw_rad
        facing = round(yaw / (math.pi / 2)) % 4
        cx, cy = base.footprint.center
        back = 0.08  # towards the wall behind the base
        x, y = cx + back * math.sin(yaw), cy - back * math.cos(yaw)
        return self.add(name, self.house.rooms[base.room], x, y, facing, w, d, z=base.height_m)

    def chairs_around(self, table: HouseObject, room: Room, n: int) -> None:
        t = table.footprint
        cands = [
            (t.center[0], t.y0 - 0.32, 0),
            (t.center[0], t.y1 + 0.32, 2),
            (t.x0 - 0.32, t.center[1], 3),
            (t.x1 + 0.32, t.center[1], 1),
        ]
        if t.width > 1.2:  # long tables seat two along each long side
            cands += [(t.x0 + t.width / 4, t.y0 - 0.32, 0), (t.x1 - t.width / 4, t.y1 + 0.32, 2)]
        placed = 0
        for x, y, facing in [cands[int(i)] for i in self.rng.permutation(len(cands))]:
            if placed >= n:
                break
            w, d = self.size("chair")
            fw, fd = (w, d) if facing % 2 == 0 else (d, w)
            rect = Rect(x - fw / 2, y - fd / 2, x + fw / 2, y + fd / 2)
            if self.free(rect, room):
                self.add("chair", room, x, y, facing, w, d)
                placed += 1


def _furnish(placer: _Placer, room: Room) -> None:
    rng, p = placer.rng, placer
    kind = room.kind
    if kind == "bedroom":
        p.against_wall("bed", room, tries=40)
        for _ in range(int(rng.integers(1, 3))):
            p.against_wall("nightstand", room)
        if rng.random() < 0.7:
            p.against_wall("wardrobe", room)
        if rng.random() < 0.3:
            stand = p.against_wall("cabinet", room)
            if stand is not None:
                p.on_top("tv", stand)
        if rng.random() < 0.4:
            p.against_wall("chair", room)
    elif kind == "bathroom":
        p.against_wall("toilet", room, tries=60)
        p.against_wall("sink", room)
        if rng.random() < 0.6:
            p.against_wall("bathtub", room)
        if rng.random() < 0.3:
            p.in_corner("plant", room)
    elif kind == "living_room":
        sofa = p.against_wall("sofa", room, tries=40)
        stand = p.against_wall("tv_stand", room, tries=40)
        if stand is not None:
            p.on_top("tv", stand)
        if sofa is not None and rng.random() < 0.7:
            p.free_standing("coffee_table", room, margin_m=0.8)
        if rng.random() < 0.6:
            p.against_wall("armchair", room)
        if rng.random() < 0.4:
            p.against_wall("chair", room)
        if rng.random() < 0.5:
            p.against_wall("shelf", room)
    elif kind == "kitchen":
        p.against_wall("counter", room, tries=40)
        if rng.random() < 0.6:
            p.against_wall("counter", room)
        p.against_wall("fridge", room)
        table = p.free_standing("dining_table", room, margin_m=0.85)
        if table is not None:
            p.chairs_around(table, room, int(rng.integers(2, 5)))
    elif kind == "office":
        desk = p.against_wall("desk", room, tries=40)
        if desk is not None:
            p.on_top("monitor", desk)
            x, y = desk.footprint.center
            yaw = desk.parts[0].yaw_rad
            facing = round(yaw / (math.pi / 2)) % 4
            fx, fy = -math.sin(yaw), math.cos(yaw)
            w, d = p.size("chair")
            off = 0.5 * (desk.footprint.depth if facing % 2 == 0 else desk.footprint.width) + 0.2
            cx, cy = x + fx * off, y + fy * off
            rect = Rect(cx - 0.27, cy - 0.27, cx + 0.27, cy + 0.27)
            if p.free(rect, room):
                p.add("chair", room, cx, cy, (facing + 2) % 4, w, d)
        p.against_wall("shelf", room)
        if rng.random() < 0.5:
            p.against_wall("cabinet", room)
    elif kind == "hallway":
        if rng.random() < 0.6:
            p.against_wall("cabinet", room)
        if rng.random() < 0.4:
            p.against_wall("chair", room)
    # plants anywhere
    for _ in range(int(rng.integers(0, 3 if kind != "hallway" else 2))):
        p.in_corner("plant", room)


def _door_keep_out(doors: list[Door]) -> list[Rect]:
    """Floor kept clear in front of doorways: 1 m deep on both sides, 0.2 m wider."""
    out = []
    for d in doors:
        if d.axis == "x":
            out.append(Rect(d.coord - 1.0, d.lo - 0.2, d.coord + 1.0, d.hi + 0.2))
        else:
            out.append(Rect(d.lo - 0.2, d.coord - 1.0, d.hi + 0.2, d.coord + 1.0))
    return out


def generate_house(seed: int) -> House:
    """The house of `seed` (deterministic: same seed, same house, on any machine)."""
    rng = np.random.default_rng(seed)
    n_rooms = int(rng.integers(3, 9))
    area = n_rooms * float(rng.uniform(11.0, 17.0))
    aspect = float(rng.uniform(0.7, 1.4))
    while True:  # grow the footprint until the partition reaches n_rooms (rarely needed)
        width = max(_snap(math.sqrt(area * aspect)), 2 * MIN_ROOM_SIDE_M + 0.2)
        depth = max(_snap(area / width), 2 * MIN_ROOM_SIDE_M + 0.2)
        bounds = Rect(0.0, 0.0, width, depth)
        rects, raw_doors = _split_rooms(rng, bounds, n_rooms)
        if len(rects) == n_rooms:
            break
        area *= 1.15
    doors = [Door(a, c, lo, hi, _room_of_door(rects, a, c, lo, hi)) for a, c, lo, hi in raw_doors]
    doors += _extra_doors(rng, rects, doors, p_extra=0.25)
    kinds = _assign_kinds(rng, rects)
    rooms = []
    for i, (rect, kind) in enumerate(zip(rects, kinds, strict=True)):
        if kind in ("bathroom", "kitchen"):
            floor = "tile"
        elif kind == "bedroom" and rng.random() < 0.5:
            floor = "carpet"
        else:
            floor = "wood"
        rooms.append(Room(i, kind, rect, pick(rng, FLOORS[floor]), pick(rng, PAINTS), floor))
    walls = wall_parts(rooms, doors, pick(rng, WOODS))
    house = House(seed, width, depth, rooms, doors, walls)
    placer = _Placer(rng, house, _door_keep_out(doors))
    for room in rooms:
        _furnish(placer, room)
    return house
