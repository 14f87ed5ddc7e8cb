"""Which rooms of a house the camera can see: 2D portal visibility through the doorways.

The walls of a generated house run from floor to ceiling and a room opens to another only
through its doorways (the lintel above a doorway only hides more), so a line of sight from the
camera into another room passes through a chain of doorways; in the floor plane, through the
segments [lo, hi] on their wall lines; and since rooms are rectangles (convex), a straight line
enters each room at most once, so only chains of distinct rooms matter. Starting from the room(s) the camera stands in with the
view wedge's angular window, each doorway narrows the window to the angles it subtends; a room
is visible when a non-empty window reaches it. The answer is conservative (a room it calls
hidden is hidden; one it calls visible may still be hidden by furniture), which is what the
renderer's culling needs: drawing less never changes a pixel.

Angles in radians, counter-clockwise from +x; positions in metres in the house frame (x east,
y north, as `house`). An arc is (start, width) with 0 < width <= 2 pi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from xgx.envs.objectnav.house import WALL_HALF_THICKNESS_M, House

TWO_PI = 2.0 * math.pi
MARGIN_RAD = math.radians(0.5)
"""widening of each doorway's arc: a pixel's footprint and rounding never hide a room"""
CAMERA_ROOM_SLACK_M = WALL_HALF_THICKNESS_M + 0.01
"""a camera this close to a room (standing in its doorway) counts as inside it"""

Arc = tuple[float, float]


@dataclass(frozen=True)
class Portal:
    room: int
    """the room on the other side"""
    a: tuple[float, float]
    b: tuple[float, float]
    """end points of the doorway on its wall line (metres)"""


def intersect(a: Arc, b: Arc) -> list[Arc]:
    """The arcs common to `a` and `b` (none, one or two pieces)."""
    out = []
    for k in (-1, 0, 1):
        lo = max(a[0], b[0] + k * TWO_PI)
        hi = min(a[0] + a[1], b[0] + b[1] + k * TWO_PI)
        if hi > lo:
            out.append((lo, hi - lo))
    return out


def segment_arc(cx: float, cy: float, p: tuple[float, float], q: tuple[float, float]) -> Arc:
    """The arc a segment subtends from (cx, cy), widened by MARGIN_RAD; the full circle when
    the camera is (nearly) on it."""
    a1 = math.atan2(p[1] - cy, p[0] - cx)
    a2 = math.atan2(q[1] - cy, q[0] - cx)
    d = (a2 - a1 + math.pi) % TWO_PI - math.pi
    if abs(abs(d) - math.pi) < 1e-6:
        return (-math.pi, TWO_PI)
    start, width = (a1, d) if d >= 0 else (a2, -d)
    return (start - MARGIN_RAD, min(width + 2 * MARGIN_RAD, TWO_PI))


class PortalGraph:
    """Rooms and their doorways, for `visible_rooms` queries."""

    def __init__(self, house: House) -> None:
        self.rects = [room.rect for room in house.rooms]
        self.portals: list[list[Portal]] = [[] for _ in house.rooms]
        for door in house.doors:
            if door.axis == "x":
                a, b = (door.coord, door.lo), (door.coord, door.hi)
            else:
                a, b = (door.lo, door.coord), (door.hi, door.coord)
            r0, r1 = door.rooms
            self.portals[r0].append(Portal(r1, a, b))
            self.portals[r1].append(Portal(r0, a, b))

    def camera_rooms(self, x: float, y: float) -> list[int]:
        s = CAMERA_ROOM_SLACK_M
        return [
            i
            for i, r in enumerate(self.rects)
            if r.x0 - s <= x <= r.x1 + s and r.y0 - s <= y <= r.y1 + s
        ]

    def visible_rooms(self, x: float, y: float, window: Arc) -> np.ndarray:
        """bool per room: reachable from the camera at (x, y) within the angular `window`."""
        visible = np.zeros(len(self.rects), bool)
        start = self.camera_rooms(x, y)
        if not start:  # outside every room (never in a valid episode): hide nothing
            visible[:] = True
            return visible
        # (room, window into it, rooms already on this chain as a bit set)
        stack: list[tuple[int, Arc, int]] = [(room, window, 1 << room) for room in start]
        visible[start] = True
        while stack:
            room, arc, chain = stack.pop()
            for portal in self.portals[room]:
                if chain >> portal.room & 1:
                    continue
                for piece in intersect(arc, segment_arc(x, y, portal.a, portal.b)):
                    visible[portal.room] = True
                    stack.append((portal.room, piece, chain | 1 << portal.room))
        return visible
