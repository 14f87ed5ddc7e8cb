"""Navigation grid and geodesics on hand-made houses with known shortest paths."""

from __future__ import annotations

import math

import numpy as np

from conftest import hand_made_house
from xgx.envs.objectnav.house import Door, Rect
from xgx.envs.objectnav.navigation import Pose, build_nav_grid, step_pose
from xgx.task.spec import AGENT_RADIUS_M, MOVE_FORWARD, TURN_LEFT, Motion

# two 4 x 4 m rooms side by side; a doorway in the x = 4 wall for y in [2.5, 3.5]
ROOMS = [Rect(0.0, 0.0, 4.0, 4.0), Rect(4.0, 0.0, 8.0, 4.0)]
DOOR = Door("x", 4.0, 2.5, 3.5, (0, 1))


def _grid():  # type: ignore[no-untyped-def]
    house = hand_made_house(ROOMS, [DOOR])
    return house, build_nav_grid(house.obstacle_rects(), house.bounds)


def test_geodesic_around_door_jamb_matches_analytic_path() -> None:
    house, grid = _grid()
    # the lower jamb (wall slabs + 4 cm wooden frame, 6 cm proud on each side) ends at y = 2.54
    # with corners C1 = (3.94, 2.54), C2 = (4.06, 2.54); inflated by r the shortest path from A to
    # B hugs both rounded corners: tangent, arc, straight 0.12 m, arc, tangent (symmetric).
    # A stands where the path bends by 2 x 33 degrees round the jamb (the field is within 2.5 cm
    # there; the worst case, 2 x 63 degrees from right in front of the wall, is 6 cm long).
    r = AGENT_RADIUS_M
    a = grid.cell_center(*grid.cell_of(2.0, 1.5))
    b = (8.0 - a[0], a[1])
    c1 = (3.94, 2.54)
    vx, vy = c1[0] - a[0], c1[1] - a[1]
    d = math.hypot(vx, vy)
    theta = math.atan2(vy, vx) + math.asin(r / d)
    expected = 2 * (math.sqrt(d * d - r * r) + r * theta) + 0.12
    target = np.zeros(grid.shape, bool)
    target[grid.cell_of(*b)] = True
    field = grid.geodesic_field(target)
    assert abs(grid.sample(field, *a) - expected) < 0.05, (grid.sample(field, *a), expected)
    # the straight line is much shorter: the wall really is in the way
    assert expected > math.dist(a, b) + 0.5
    # fast marching alone over-estimates this path; the any-angle refinement removes most of it
    assert (
        grid.sample(grid.geodesic_field(target, refine=False), *a) > grid.sample(field, *a) + 0.02
    )


def test_geodesic_in_open_room_is_euclidean() -> None:
    house, grid = _grid()
    target = np.zeros(grid.shape, bool)
    goal = grid.cell_center(*grid.cell_of(3.0, 3.0))
    target[grid.cell_of(*goal)] = True
    field = grid.geodesic_field(target)
    for p in [(1.0, 1.0), (0.5, 3.0), (3.0, 0.6), (2.2, 1.7)]:
        assert abs(grid.sample(field, *p) - math.dist(p, goal)) < 0.03


def test_navigable_respects_agent_radius() -> None:
    house, grid = _grid()
    assert grid.is_navigable(2.0, 2.0)
    assert grid.is_navigable(4.0, 3.0)  # the middle of the doorway
    assert not grid.is_navigable(4.0, 1.0)  # inside the wall
    face = 4.0 - 0.05
    assert grid.is_navigable(face - AGENT_RADIUS_M - 0.04, 1.0)
    assert not grid.is_navigable(face - AGENT_RADIUS_M + 0.03, 1.0)
    assert not grid.is_navigable(-1.0, 1.0)


def test_kinematics_forward_turn_and_collision() -> None:
    house, grid = _grid()
    motion = Motion()
    pose, hit = step_pose(grid, Pose(2.0, 2.0, 0.0), MOVE_FORWARD, motion)
    assert not hit and math.isclose(pose.x_m, 2.25) and math.isclose(pose.y_m, 2.0)
    pose, _ = step_pose(grid, pose, TURN_LEFT, motion)
    assert math.isclose(pose.yaw_rad, math.radians(30))
    # facing the wall from 0.2 m beyond the radius: the move would enter it, so the agent stays
    start = Pose(3.95 - AGENT_RADIUS_M - 0.1, 1.0, 0.0)
    pose, hit = step_pose(grid, start, MOVE_FORWARD, motion)
    assert hit and pose == start
    # with sliding, a 45-degree move into the wall keeps its component along the wall
    slide = Motion(sliding=True)
    pose, hit = step_pose(grid, Pose(start.x_m, 1.0, math.radians(45)), MOVE_FORWARD, slide)
    assert hit and math.isclose(pose.x_m, start.x_m) and pose.y_m > 1.1


def test_view_points_are_within_one_metre_and_not_behind_walls() -> None:
    from conftest import box_object
    from xgx.envs.objectnav.scene import build_scene

    bed = box_object("bed", Rect(4.1, 0.5, 5.0, 1.5), 0.5)  # in room B, against the x = 4 wall
    house = hand_made_house(ROOMS, [DOOR], [bed])
    scene = build_scene(house)
    vp = scene.view_points(bed)
    assert vp.any()
    xs, ys = scene.grid.centers()
    jj, ii = np.meshgrid(np.arange(len(xs)), np.arange(len(ys)))
    cx, cy = xs[jj[vp]], ys[ii[vp]]
    assert (cx > 4.0).all()  # room A is within 1 m of the bed, but behind the wall
    assert max(bed.footprint.distance_to(x, y) for x, y in zip(cx, cy, strict=True)) <= 1.0
    assert scene.grid.is_navigable(3.6, 1.0) and not vp[scene.grid.cell_of(3.6, 1.0)]


def test_any_angle_graph_is_reused_per_grid_and_rebuilt_when_the_grid_changes() -> None:
    """A second goal on the same grid reuses the any-angle graph and gives the field a fresh
    grid gives; replacing `navigable` (closing the doorway) rebuilds it."""
    _, grid = _grid()
    _, fresh = _grid()
    a, b = np.zeros(grid.shape, bool), np.zeros(grid.shape, bool)
    a[grid.cell_of(1.0, 1.0)] = True
    b[grid.cell_of(7.0, 1.0)] = True
    grid.any_angle_field(a)
    graph = grid._any_angle_graph(4)
    assert np.array_equal(grid.any_angle_field(b), fresh.any_angle_field(b))
    assert grid._any_angle_graph(4) is graph
    closed = grid.navigable.copy()
    closed[:, grid.cell_of(4.0, 0.0)[1]] = False
    grid.navigable = closed
    assert np.isinf(grid.sample(grid.any_angle_field(b), 1.0, 1.0))
