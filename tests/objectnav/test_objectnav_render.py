"""Renderer against hand-computed geometry: wall depth, an object's projected box, culling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.path import Path

from conftest import box_object, hand_made_house
from xgx.envs.objectnav.house import WALL_HALF_THICKNESS_M, Rect, generate_house
from xgx.envs.objectnav.render import HouseRenderer
from xgx.task.camera import Camera, camera_preset
from xgx.task.spec import CATEGORY_ID

ROOM = Rect(0.0, 0.0, 4.0, 4.0)
WALL_FACE_X = ROOM.x1 - WALL_HALF_THICKNESS_M  # inner face of the +x wall


@pytest.fixture(scope="module")
def renderer() -> HouseRenderer:
    r = HouseRenderer(Camera(width=160, height=120))
    yield r
    r.close()


def test_depth_equals_distance_to_wall(renderer: HouseRenderer) -> None:
    renderer.set_house(hand_made_house([ROOM], []))
    x = 1.0
    frame = renderer.render(x, 2.0, 0.0, 0.0)
    cam = renderer.camera
    # z-depth is constant over a wall facing the camera: every pixel of the central band
    band = frame.depth_m[
        cam.height // 2 - 20 : cam.height // 2 + 20, cam.width // 2 - 30 : cam.width // 2 + 30
    ]
    assert np.abs(band - (WALL_FACE_X - x)).max() < 0.01
    # tilted up by 30 degrees the optical axis meets the wall 1.5 m away at z = 1.5 / cos(30)
    x = WALL_FACE_X - 1.5
    frame = renderer.render(x, 2.0, 0.0, math.radians(30))
    centre = frame.depth_m[
        cam.height // 2 - 1 : cam.height // 2 + 1, cam.width // 2 - 1 : cam.width // 2 + 1
    ]
    assert np.abs(centre - 1.5 / math.cos(math.radians(30))).max() < 0.01


def test_depth_of_floor_pixel(renderer: HouseRenderer) -> None:
    """A pixel row below the horizon sees the floor at z = h / ((v + 0.5 - cy) / fy)."""
    renderer.set_house(hand_made_house([ROOM], []))
    frame = renderer.render(0.6, 2.0, 0.0, 0.0)
    cam = renderer.camera
    v = cam.height - 5
    expected = cam.height_m / ((v + 0.5 - cam.cy) / cam.fy)
    assert abs(float(frame.depth_m[v, cam.width // 2]) - expected) < 0.01
    assert (frame.semantic == -1).all()


def test_semantic_mask_matches_projected_box(renderer: HouseRenderer) -> None:
    rect = Rect(2.6, 1.6, 3.0, 2.6)  # a 0.4 x 1.0 x 0.7 m box ahead of the camera, off-centre
    height = 0.7
    house = hand_made_house([ROOM], [], [box_object("bed", rect, height)])
    renderer.set_house(house)
    cam_x, cam_y = 0.8, 2.3
    frame = renderer.render(cam_x, cam_y, 0.0, 0.0)
    cam = renderer.camera
    mask = frame.semantic == CATEGORY_ID["bed"]
    assert set(np.unique(frame.semantic)) == {-1, CATEGORY_ID["bed"]}
    # project the 8 corners: camera looks along +x; camera x right = -y world, y down = -z world
    corners = [
        (x, y, z) for x in (rect.x0, rect.x1) for y in (rect.y0, rect.y1) for z in (0.0, height)
    ]
    uv = []
    for x, y, z in corners:
        depth, right, down = x - cam_x, -(y - cam_y), -(z - cam.height_m)
        uv.append((cam.cx + cam.fx * right / depth, cam.cy + cam.fy * down / depth))
    hull = _convex_hull(np.array(uv))
    vs, us = np.mgrid[0 : cam.height, 0 : cam.width]
    inside = (
        Path(hull)
        .contains_points(np.stack([us.ravel() + 0.5, vs.ravel() + 0.5], 1))
        .reshape(mask.shape)
    )
    iou = (mask & inside).sum() / (mask | inside).sum()
    assert iou > 0.95, iou
    # and the object's front face is at its analytic depth
    assert abs(float(np.median(frame.depth_m[mask])) - (rect.x0 - cam_x)) < 0.05


def _convex_hull(points: np.ndarray) -> np.ndarray:
    pts = sorted(map(tuple, points))

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while (
                len(out) >= 2
                and (out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])
                <= 0
            ):
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def test_culling_changes_nothing() -> None:
    r = HouseRenderer(camera_preset("128"))
    rng = np.random.default_rng(0)
    for seed in (1, 2):
        house = generate_house(seed)
        r.set_house(house)
        for k in range(12):
            room = house.rooms[k % len(house.rooms)].interior
            x, y = (
                rng.uniform(room.x0 + 0.3, room.x1 - 0.3),
                rng.uniform(room.y0 + 0.3, room.y1 - 0.3),
            )
            yaw, tilt = rng.uniform(-np.pi, np.pi), float(rng.choice([-0.52, 0.0, 0.52]))
            r.culling = True
            a = r.render(x, y, yaw, tilt)
            r.culling = False
            b = r.render(x, y, yaw, tilt)
            assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.semantic, b.semantic)
            assert np.array_equal(a.depth_m, b.depth_m)
    r.close()


def test_camera_intrinsics_and_presets() -> None:
    cam = camera_preset("paper")
    assert (cam.width, cam.height, cam.height_m) == (640, 480, 0.88)
    assert math.isclose(cam.fx, 320 / math.tan(math.radians(79) / 2))
    assert camera_preset("128").width == 128 and camera_preset("320x240").height == 240
    with pytest.raises(ValueError, match="unknown camera preset"):
        camera_preset("huge")


def test_renderers_in_one_process_do_not_draw_into_each_other() -> None:
    """Two renderers of different sizes and houses, frames interleaved, a third one closed in
    between: each gives the frames it gives alone (renderers used to draw into whichever GL
    context was made current last, or into none after another renderer closed)."""
    poses = [(1.5, 1.5, 0.3), (2.0, 1.2, 2.0), (1.2, 2.2, -1.0)]

    def solo(camera: str, seed: int) -> list[np.ndarray]:
        r = HouseRenderer(camera_preset(camera))
        r.set_house(generate_house(seed))
        frames = [r.render(*p).rgb for p in poses]
        r.close()
        return frames

    small_alone, large_alone = solo("32x32", 3), solo("128", 4)
    small, large = HouseRenderer(camera_preset("32x32")), HouseRenderer(camera_preset("128"))
    small.set_house(generate_house(3))
    large.set_house(generate_house(4))  # the last context made current
    for k, p in enumerate(poses):
        other = HouseRenderer(camera_preset("64x48"))
        other.close()  # frees its context: none is current now
        np.testing.assert_array_equal(small.render(*p).rgb, small_alone[k])
        np.testing.assert_array_equal(large.render(*p).rgb, large_alone[k])
    small.close()
    large.close()


def test_house_switches_reuse_compiled_houses_and_draw_the_same_frames() -> None:
    """A renderer going A -> B -> A -> B (compiled houses cached, one GL context reused across
    houses) draws the frames a fresh renderer draws of each house, to the bit; a house is
    compiled once while it stays in the cache."""
    houses = [generate_house(5), generate_house(6)]
    poses = [(1.5, 1.5, 0.3, 0.0), (2.0, 1.2, 2.0, -0.52), (1.2, 2.2, -1.0, 0.52)]

    def frames(r: HouseRenderer) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        return [(f.rgb, f.depth_m, f.semantic) for f in (r.render(*p) for p in poses)]

    fresh = []
    for house in houses:
        r = HouseRenderer(camera_preset("64x64"))
        r.set_house(house)
        fresh.append(frames(r))
        r.close()
    r = HouseRenderer(camera_preset("64x64"))
    models = {}
    for k in (0, 1, 0, 1):
        r.set_house(houses[k])
        assert models.setdefault(k, r.model) is r.model  # compiled once
        assert models.setdefault("context", r._context) is r._context  # made once
        for got, want in zip(frames(r), fresh[k], strict=True):
            for a, b in zip(got, want, strict=True):
                np.testing.assert_array_equal(a, b)
    r.close()
