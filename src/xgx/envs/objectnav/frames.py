"""Labelled RGB-D frames rendered in ObjectNav houses: the segmenter's training and test data.

Poses stand on navigable cells of the navigation grid (the agent could be there), at the
agent's camera height, with a random tilt from the env's tilt steps. A fraction
`object_fraction` of the views is aimed at an ObjectNav object (its category drawn uniformly
among those present, so rare categories are not starved) from `distance_m` away with a yaw
jitter; the others look in a uniform random direction. Train and validation frames come from
disjoint house seed ranges (`SPLIT_SEEDS`). Arrays: `rgb` uint8 (N, H, W, 3), `depth_m`
float16 (N, H, W) metres (0 = invalid), `semantic` int8 (N, H, W) category ids (-1 other),
`house` int32 (N,) seeds, `pose` float32 (N, 4) = x (m), y (m), yaw (rad), tilt (rad).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from xgx.envs.objectnav.dataset import SPLIT_SEEDS
from xgx.envs.objectnav.house import GENERATOR_VERSION
from xgx.envs.objectnav.render import HouseRenderer
from xgx.envs.objectnav.scene import Scene, categories_in, load_scene
from xgx.task.camera import Camera


@dataclass
class FrameConfig:
    """Which frames to render."""

    split: str = "train"
    """house split (train / val / test: disjoint seed ranges)"""
    houses: int = 100
    """number of houses, seeds first_house .. first_house + houses - 1"""
    frames_per_house: int = 40
    """frames rendered in each house"""
    first_house: int | None = None
    """first house seed (default: the split's first seed)"""
    width: int = 128
    """image width (pixels)"""
    height: int = 128
    """image height (pixels)"""
    object_fraction: float = 0.7
    """fraction of views aimed at an ObjectNav object"""
    distance_m: tuple[float, float] = (0.4, 4.0)
    """range of distances from an aimed-at object's footprint"""
    yaw_jitter_deg: float = 35.0
    """aimed views: yaw = bearing to the object + uniform(-jitter, jitter)"""
    tilts_deg: tuple[float, ...] = (0.0, -30.0, 30.0)
    """camera tilts (the env's look_up / look_down steps)"""
    tilt_probs: tuple[float, ...] = (0.7, 0.2, 0.1)
    """probability of each tilt"""
    seed: int = 0
    """pose sampling seed"""

    @property
    def first(self) -> int:
        return SPLIT_SEEDS[self.split] if self.first_house is None else self.first_house

    @property
    def camera(self) -> Camera:
        return Camera(width=self.width, height=self.height)

    def key(self) -> str:
        """Cache key: the config and the house generator's version."""
        blob = json.dumps({**asdict(self), "generator": GENERATOR_VERSION}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:12]


@dataclass
class Frames:
    rgb: np.ndarray
    depth_m: np.ndarray
    semantic: np.ndarray
    house: np.ndarray
    pose: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))

    def __len__(self) -> int:
        return int(self.rgb.shape[0])

    def subset(self, index: np.ndarray | slice) -> Frames:
        return Frames(
            self.rgb[index],
            self.depth_m[index],
            self.semantic[index],
            self.house[index],
            self.pose[index],
        )


def sample_poses(
    scene: Scene, n: int, cfg: FrameConfig, rng: np.random.Generator
) -> list[tuple[float, float, float, float]]:
    """`n` camera poses (x_m, y_m, yaw_rad, tilt_rad) on navigable cells of `scene`."""
    grid = scene.grid
    free = np.argwhere(grid.navigable)
    cats = categories_in(scene)
    near_cells: dict[int, np.ndarray] = {}
    poses = []
    lo, hi = cfg.distance_m
    for _ in range(n):
        tilt = math.radians(float(rng.choice(cfg.tilts_deg, p=cfg.tilt_probs)))
        if cats and rng.random() < cfg.object_fraction:
            objects = scene.house.objects_of(cats[int(rng.integers(len(cats)))])
            obj = objects[int(rng.integers(len(objects)))]
            key = obj.object_id
            if key not in near_cells:
                ring = grid.cells_near(obj.footprint, hi) & ~grid.cells_near(obj.footprint, lo)
                near_cells[key] = np.argwhere(ring & grid.navigable)
            cells = near_cells[key]
            if len(cells):
                i, j = cells[int(rng.integers(len(cells)))]
                x, y = grid.cell_center(int(i), int(j))
                ox, oy = obj.footprint.center
                jitter = math.radians(cfg.yaw_jitter_deg) * float(rng.uniform(-1, 1))
                poses.append((x, y, math.atan2(oy - y, ox - x) + jitter, tilt))
                continue
        i, j = free[int(rng.integers(len(free)))]
        x, y = grid.cell_center(int(i), int(j))
        poses.append((x, y, float(rng.uniform(-math.pi, math.pi)), tilt))
    return poses


def render_frames(cfg: FrameConfig, progress: bool = True) -> Frames:
    """Render `cfg.houses * cfg.frames_per_house` labelled frames (rich progress bar on stderr)."""
    from rich.console import Console
    from rich.progress import Progress

    n = cfg.houses * cfg.frames_per_house
    h, w = cfg.height, cfg.width
    out = Frames(
        np.empty((n, h, w, 3), np.uint8),
        np.empty((n, h, w), np.float16),
        np.empty((n, h, w), np.int8),
        np.empty(n, np.int32),
        np.empty((n, 4), np.float32),
    )
    renderer = HouseRenderer(cfg.camera)
    rng = np.random.default_rng([cfg.seed, cfg.first])
    k = 0
    with Progress(console=Console(stderr=True), transient=True, disable=not progress) as bar:
        task = bar.add_task(f"render {cfg.split} frames", total=n)
        for seed in range(cfg.first, cfg.first + cfg.houses):
            scene = load_scene(seed)
            renderer.set_house(scene.house)
            for x, y, yaw, tilt in sample_poses(scene, cfg.frames_per_house, cfg, rng):
                f = renderer.render(x, y, yaw, tilt)
                out.rgb[k], out.depth_m[k], out.semantic[k] = f.rgb, f.depth_m, f.semantic
                out.house[k], out.pose[k] = seed, (x, y, yaw, tilt)
                k += 1
                bar.advance(task)
    renderer.close()
    return out


def cache_dir() -> Path:
    return Path(os.environ.get("XGX_DATA_DIR", "data")) / "segmenter"


def load_or_render(cfg: FrameConfig, progress: bool = True, cache: bool = True) -> Frames:
    """The frames of `cfg`, from `data/segmenter/{split}_{key}.npz` when rendered before."""
    path = cache_dir() / f"{cfg.split}_{cfg.key()}.npz"
    if cache and path.exists():
        with np.load(path) as z:
            return Frames(z["rgb"], z["depth_m"], z["semantic"], z["house"], z["pose"])
    frames = render_frames(cfg, progress)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
        np.savez(tmp, **asdict(frames))
        tmp.replace(path)
    return frames
