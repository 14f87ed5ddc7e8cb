"""Drawing shared by the viewers: the top-down map, pose and path marks, depth and semantic
colouring, and the video frame that stacks camera images over the map.

Map raster: `PX_PER_M` pixels per metre, image rows run north to south (y decreases downwards),
columns west to east; a world point (x, y) lands at column x * s, row (depth_m - y) * s.
"""

from __future__ import annotations

import math

import numpy as np

from xgx.envs.objectnav.house import House
from xgx.envs.objectnav.scene import Scene
from xgx.task.spec import CATEGORIES

PX_PER_M = 40
CATEGORY_RGB = np.array(
    [
        (230, 25, 75),  # chair
        (60, 180, 75),  # bed
        (128, 128, 0),  # plant
        (67, 99, 216),  # toilet
        (245, 130, 49),  # tv_monitor
        (145, 30, 180),  # sofa
        (40, 40, 40),  # -1: anything else
    ],
    np.uint8,
)


def colour_semantic(semantic: np.ndarray) -> np.ndarray:
    """uint8 [H, W, 3] from category ids (-1 dark grey)."""
    return CATEGORY_RGB[np.where(semantic < 0, len(CATEGORIES), semantic)]


def colour_depth(depth_m: np.ndarray, max_m: float = 6.0) -> np.ndarray:
    """uint8 [H, W, 3] turbo colour map of metric depth; invalid (0) is black."""
    import matplotlib

    d = np.squeeze(depth_m)
    rgb = (matplotlib.colormaps["turbo"](np.clip(d / max_m, 0, 1))[..., :3] * 255).astype(np.uint8)
    rgb[d <= 0] = 0
    return rgb


def _fill(
    img: np.ndarray, house: House, x0: float, y0: float, x1: float, y1: float, rgb: object
) -> None:
    s, h = PX_PER_M, img.shape[0]
    c0, c1 = max(0, int(round(x0 * s))), min(img.shape[1], int(round(x1 * s)))
    r0, r1 = max(0, int(round(h - y1 * s))), min(h, int(round(h - y0 * s)))
    img[r0:r1, c0:c1] = rgb


def map_image(scene: Scene, category: str | None = None) -> np.ndarray:
    """uint8 top-down map: floors, navigable area, goal view points, objects, walls."""
    house = scene.house
    s = PX_PER_M
    img = np.full((int(round(house.depth_m * s)), int(round(house.width_m * s)), 3), 255, np.uint8)
    for room in house.rooms:
        floor = np.array(room.floor_rgba[:3]) * 0.45 + 0.55
        _fill(
            img,
            house,
            room.rect.x0,
            room.rect.y0,
            room.rect.x1,
            room.rect.y1,
            (floor * 255).astype(np.uint8),
        )
    # navigable cells (and the goal's view points) as tints, resampled from the 5 cm grid
    grid = scene.grid
    rows = (
        (house.depth_m - (np.arange(img.shape[0]) + 0.5) / s - grid.origin_xy[1]) / grid.cell_size_m
    ).astype(int)
    cols = (((np.arange(img.shape[1]) + 0.5) / s - grid.origin_xy[0]) / grid.cell_size_m).astype(
        int
    )
    rows, cols = rows.clip(0, grid.shape[0] - 1), cols.clip(0, grid.shape[1] - 1)
    nav = grid.navigable[np.ix_(rows, cols)]
    img[nav] = (img[nav] * 0.8 + np.array([255, 255, 255]) * 0.2).astype(np.uint8)
    if category is not None:
        goal = scene.goal_mask(category)[np.ix_(rows, cols)]
        img[goal] = (img[goal] * 0.5 + np.array([120, 230, 120]) * 0.5).astype(np.uint8)
    for obj in house.objects:
        f = obj.footprint
        colour = (
            CATEGORY_RGB[obj.category_id]
            if obj.category is not None
            else np.array([150, 150, 150], np.uint8)
        )
        shade = (
            np.array([90, 90, 90], np.uint8)
            if obj.category is not None
            else np.array([110, 110, 110], np.uint8)
        )
        if obj.category is None and not obj.obstacle:
            continue
        _fill(img, house, f.x0, f.y0, f.x1, f.y1, shade)
        _fill(img, house, f.x0 + 0.03, f.y0 + 0.03, f.x1 - 0.03, f.y1 - 0.03, colour)
    for rect in house.wall_rects():
        _fill(img, house, rect.x0, rect.y0, rect.x1, rect.y1, (45, 45, 50))
    return img


def to_pixel(house: House, x: float, y: float) -> tuple[int, int]:
    """(row, col) of world point (x, y) on the map."""
    return int(round((house.depth_m - y) * PX_PER_M)), int(round(x * PX_PER_M))


def draw_pose(
    img: np.ndarray,
    house: House,
    x: float,
    y: float,
    yaw: float,
    rgb: tuple[int, int, int],
    radius_m: float = 0.18,
) -> None:
    r0, c0 = to_pixel(house, x, y)
    rr = int(radius_m * PX_PER_M)
    yy, xx = np.ogrid[-rr : rr + 1, -rr : rr + 1]
    disc = yy**2 + xx**2 <= rr**2
    for dr, dc in np.argwhere(disc) - rr:
        if 0 <= r0 + dr < img.shape[0] and 0 <= c0 + dc < img.shape[1]:
            img[r0 + dr, c0 + dc] = rgb
    draw_line(img, house, [(x, y), (x + 0.4 * math.cos(yaw), y + 0.4 * math.sin(yaw))], (0, 0, 0))


def draw_line(
    img: np.ndarray,
    house: House,
    points: list[tuple[float, float]],
    rgb: tuple[int, int, int],
    width: int = 1,
) -> None:
    for (xa, ya), (xb, yb) in zip(points[:-1], points[1:], strict=True):
        n = max(2, int(math.hypot(xb - xa, yb - ya) * PX_PER_M * 2))
        for t in np.linspace(0, 1, n):
            r, c = to_pixel(house, xa + (xb - xa) * t, ya + (yb - ya) * t)
            img[max(0, r - width) : r + width + 1, max(0, c - width) : c + width + 1] = rgb


def stack_frame(rows: list[np.ndarray], map_img: np.ndarray, fill: int) -> np.ndarray:
    """A video frame: `rows` (uint8 images of one width) stacked, then the map scaled to that
    width (at most 1.5x the first row's height) and centred; padded to multiples of 16 (the
    codec's macro block) with `fill`."""
    top = rows[0]
    scale = min(top.shape[1] / map_img.shape[1], 1.5 * top.shape[0] / map_img.shape[0])
    r = (np.arange(int(map_img.shape[0] * scale)) / scale).astype(int).clip(0, map_img.shape[0] - 1)
    c = (np.arange(int(map_img.shape[1] * scale)) / scale).astype(int).clip(0, map_img.shape[1] - 1)
    small = map_img[np.ix_(r, c)]
    bottom = np.full((small.shape[0], top.shape[1], 3), fill, np.uint8)
    left = (top.shape[1] - small.shape[1]) // 2
    bottom[:, left : left + small.shape[1]] = small
    frame = np.concatenate([*rows, bottom], axis=0)
    pad = (-frame.shape[0]) % 16, (-frame.shape[1]) % 16
    return np.pad(frame, ((0, pad[0]), (0, pad[1]), (0, 0)), constant_values=fill)
