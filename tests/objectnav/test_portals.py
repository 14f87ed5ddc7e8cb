"""Room visibility through doorways (xgx.envs.objectnav.portals) on hand-made houses, and the
renderer's culling with it: frames identical to drawing everything, at poses in doorways too."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import box_object, hand_made_house
from xgx.envs.objectnav.house import Door, Rect, generate_house
from xgx.envs.objectnav.portals import PortalGraph, intersect, segment_arc
from xgx.envs.objectnav.render import HouseRenderer
from xgx.task.camera import camera_preset

FULL = (-math.pi, 2 * math.pi)


def wedge(yaw_deg: float, half_deg: float = 45.0) -> tuple[float, float]:
    return (math.radians(yaw_deg - half_deg), math.radians(2 * half_deg))


def three_rooms_in_a_row() -> PortalGraph:
    """Rooms 0 | 1 | 2 along x (4 m each, 4 m deep); doorways at y in [0.5, 1.5] between 0 and
    1, and at y in [2.8, 3.5] between 1 and 2."""
    rects = [Rect(0, 0, 4, 4), Rect(4, 0, 8, 4), Rect(8, 0, 12, 4)]
    doors = [Door("x", 4.0, 0.5, 1.5, (0, 1)), Door("x", 8.0, 2.8, 3.5, (1, 2))]
    return PortalGraph(hand_made_house(rects, doors))


def test_arcs_by_hand() -> None:
    # a segment straight ahead, 1 m away, 2 m wide, subtends +-45 degrees (plus the margin)
    start, width = segment_arc(0.0, 0.0, (1.0, -1.0), (1.0, 1.0))
    assert math.degrees(start) == pytest.approx(-45.5) and math.degrees(width) == pytest.approx(91)
    assert segment_arc(0.0, 0.0, (0.0, -1.0), (0.0, 1.0)) == FULL  # standing on it
    # arcs across the +-pi seam
    pieces = intersect(
        (math.radians(170), math.radians(20)), (math.radians(-175), math.radians(10))
    )
    assert len(pieces) == 1 and math.degrees(pieces[0][1]) == pytest.approx(5)
    assert intersect(wedge(0, 10), wedge(90, 10)) == []


def test_rooms_seen_through_doorways() -> None:
    g = three_rooms_in_a_row()
    # in room 0 facing the doorway to room 1 (east, low y): 1 is seen; 2's doorway (high y,
    # beyond) is outside the window the first doorway leaves
    assert g.visible_rooms(2.0, 1.0, wedge(0)).tolist() == [True, True, False]
    # facing west: only the room it stands in
    assert g.visible_rooms(2.0, 1.0, wedge(180)).tolist() == [True, False, False]
    # in room 1 with the full circle: both neighbours
    assert g.visible_rooms(6.0, 2.0, FULL).tolist() == [True, True, True]
    # from room 0, a line through both doorways exists (low-left to high-right): room 2 is seen
    assert g.visible_rooms(0.5, 0.2, wedge(25, 30)).tolist() == [True, True, True]
    # standing in the doorway between 0 and 1: both are rooms it stands in
    assert g.visible_rooms(4.0, 1.0, wedge(90, 10))[:2].all()


def test_culling_with_portals_draws_fewer_geoms_and_changes_no_pixel() -> None:
    """Poses all over generated houses, doorways included: portal + wedge culling gives the
    frames of drawing every geom, bit for bit, and draws fewer geoms than the wedge alone."""
    r = HouseRenderer(camera_preset("128"))
    rng = np.random.default_rng(1)
    drawn = {"portals": 0, "wedge": 0}
    for seed in (3, 4, 5):
        house = generate_house(seed)
        r.set_house(house)
        poses = []
        for door in house.doors:  # in each doorway, looking along and across it
            x, y = door.center
            poses += [(x, y, float(rng.uniform(-np.pi, np.pi))) for _ in range(2)]
        for _ in range(16):
            room = house.rooms[int(rng.integers(len(house.rooms)))].interior
            poses.append(
                (
                    float(rng.uniform(room.x0 + 0.2, room.x1 - 0.2)),
                    float(rng.uniform(room.y0 + 0.2, room.y1 - 0.2)),
                    float(rng.uniform(-np.pi, np.pi)),
                )
            )
        for x, y, yaw in poses:
            tilt = float(rng.choice([-0.52, 0.0, 0.52]))
            r.culling = True
            a = r.render(x, y, yaw, tilt)
            drawn["portals"] += int(r._cull(x, y, yaw, tilt).sum())
            r.portal_culling = False
            drawn["wedge"] += int(r._cull(x, y, yaw, tilt).sum())
            r.portal_culling = True
            r.culling = False
            b = r.render(x, y, yaw, tilt)
            assert np.array_equal(a.rgb, b.rgb), (seed, x, y, yaw, tilt)
            assert np.array_equal(a.semantic, b.semantic) and np.array_equal(a.depth_m, b.depth_m)
    r.close()
    assert drawn["portals"] < 0.9 * drawn["wedge"]


def test_segmentation_needs_the_front_most_surface() -> None:
    """A goal object behind a wall-height box of no category is not labelled: the category-only
    segmentation pass keeps a pixel only where the goal drew the first pass's front surface."""
    rects = [Rect(0, 0, 6, 4)]
    chair = box_object("chair", Rect(4.0, 1.7, 4.6, 2.3), 0.9, object_id=0)
    screen = box_object(None, Rect(3.0, 1.0, 3.1, 3.0), 2.4, object_id=1)
    r = HouseRenderer(camera_preset("128"))
    r.set_house(hand_made_house(rects, [], [chair]))
    assert (r.render(1.0, 2.0, 0.0).semantic == 0).sum() > 100
    r.set_house(hand_made_house(rects, [], [chair, screen]))
    assert (r.render(1.0, 2.0, 0.0).semantic == 0).sum() == 0
    r.close()
