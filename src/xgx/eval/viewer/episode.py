"""`xgx objectnav view`: see an episode. A PNG of the top-down map (rooms, objects by category,
goal view points, start, trajectory) beside the egocentric RGB | depth | semantic, or (`--video`)
an MP4 of the whole episode for any registered agent; `--gallery` adds one view per category.

Drawing (map raster, colours): `xgx.eval.viewer.draw`.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tyro

from xgx.envs.objectnav.scene import Scene
from xgx.eval.viewer.draw import (
    CATEGORY_RGB,
    colour_depth,
    colour_semantic,
    draw_line,
    draw_pose,
    map_image,
    stack_frame,
)
from xgx.task.spec import CATEGORIES


def episode_figure(
    scene: Scene,
    category: str,
    trajectory: list[tuple[float, float, float]],
    rgb: np.ndarray,
    depth_m: np.ndarray,
    semantic: np.ndarray,
    title: str,
    path: str | Path,
) -> None:
    """PNG: the map with start (green) and trajectory (blue) beside RGB, depth and semantic."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    house = scene.house
    img = map_image(scene, category)
    draw_line(img, house, [(p[0], p[1]) for p in trajectory], (30, 60, 220))
    draw_pose(img, house, *trajectory[0], (20, 170, 20))
    draw_pose(img, house, *trajectory[-1], (220, 30, 30))
    fig = plt.figure(figsize=(15, 8), dpi=110)
    gs = fig.add_gridspec(3, 2, width_ratios=[1.6, 1])
    ax = fig.add_subplot(gs[:, 0])
    ax.imshow(img, extent=(0, house.width_m, 0, house.depth_m))
    for room in house.rooms:
        cx, cy = room.rect.center
        ax.text(
            cx,
            room.rect.y1 - 0.25,
            room.kind.replace("_", " "),
            ha="center",
            va="top",
            fontsize=9,
            color="#333",
        )
    for obj in house.objects:
        if obj.category is not None:
            ax.text(
                *obj.footprint.center,
                obj.category.replace("_monitor", ""),
                ha="center",
                va="center",
                fontsize=6,
                color="white",
            )
    handles = [
        matplotlib.patches.Patch(color=CATEGORY_RGB[i] / 255, label=name)
        for i, name in enumerate(CATEGORIES)
    ] + [
        matplotlib.patches.Patch(
            color=(120 / 255, 230 / 255, 120 / 255), label=f"view points ({category})"
        )
    ]
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(0, -0.07),
        ncol=4,
        fontsize=8,
        frameon=False,
    )
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    for k, (image, name) in enumerate(
        (
            (rgb, "RGB"),
            (colour_depth(depth_m), "depth (0-6 m)"),
            (colour_semantic(semantic), "semantic"),
        )
    ):
        a = fig.add_subplot(gs[k, 1])
        a.imshow(image)
        a.set_title(name, fontsize=9)
        a.axis("off")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def gallery_figure(scene: Scene, renderer: object, path: str | Path, title: str) -> None:
    """PNG: for each ObjectNav category in the house, RGB / depth / semantic from 1.6 m in front."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    views = []
    for category in scene.house.categories_present():
        obj = scene.house.objects_of(category)[0]
        pose = viewing_pose(scene, obj.object_id)
        if pose is not None:
            frame = renderer.render(*pose, math.radians(-15))  # type: ignore[attr-defined]
            views.append((category, frame))
    fig, axes = plt.subplots(len(views), 3, figsize=(9, 2.4 * len(views)), dpi=100, squeeze=False)
    for row, (category, frame) in zip(axes, views, strict=True):
        for a, image in zip(
            row,
            (frame.rgb, colour_depth(frame.depth_m), colour_semantic(frame.semantic)),
            strict=True,
        ):
            a.imshow(image)
            a.axis("off")
        row[0].set_title(category, fontsize=9, loc="left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def viewing_pose(
    scene: Scene, object_id: int, distance_m: float = 1.6
) -> tuple[float, float, float] | None:
    """A navigable (x, y, yaw) about `distance_m` from the object, facing it, walls not in between."""
    obj = next(o for o in scene.house.objects if o.object_id == object_id)
    grid = scene.grid
    ring = grid.cells_near(obj.footprint, distance_m + 0.3) & ~grid.cells_near(
        obj.footprint, distance_m - 0.3
    )
    cells = np.argwhere(ring & grid.navigable)
    if len(cells) == 0:
        return None
    front = obj.parts[0].yaw_rad
    fx, fy = -math.sin(front), math.cos(front)
    cx, cy = obj.footprint.center
    best, best_score = None, -math.inf
    for i, j in cells[:: max(1, len(cells) // 400)]:
        x, y = grid.cell_center(int(i), int(j))
        d = math.hypot(x - cx, y - cy)
        score = ((x - cx) * fx + (y - cy) * fy) / max(d, 1e-6)
        if score > best_score and not _blocked(scene, x, y, cx, cy):
            best, best_score = (x, y, math.atan2(cy - y, cx - x)), score
    return best


def _blocked(scene: Scene, x0: float, y0: float, x1: float, y1: float) -> bool:
    walls = [r.expand(0.01) for r in scene.house.wall_rects()]
    for t in np.linspace(0.0, 1.0, 100):
        x, y = x0 + (x1 - x0) * t, y0 + (y1 - y0) * t
        if any(r.x0 < x < r.x1 and r.y0 < y < r.y1 for r in walls):
            return True
    return False


@dataclass
class ViewConfig:
    """Write a PNG (or MP4) of an ObjectNav episode run by an agent."""

    split: str = "val"
    """dataset split"""
    dataset: str | None = None
    """episode file (overrides --split)"""
    episode: int = 0
    """episode index in the file"""
    agent: str = "shortest_path"
    """registered agent that drives the trajectory"""
    camera: str = "paper"
    """camera preset"""
    at_step: int = -1
    """egocentric views at this step of the run (0 = the start, -1 = the end)"""
    video: bool = False
    """also write an MP4 of the whole episode"""
    gallery: bool = False
    """also write one view of each category present in the house"""
    out: str | None = None
    """output PNG (default: runs/view/{split}_{episode}.png)"""


def main(argv: list[str]) -> int:
    import imageio.v3 as iio

    from xgx.agents.registry import make_agent
    from xgx.envs.objectnav import dataset as ds
    from xgx.envs.objectnav.env import ObjectNavEnv

    cfg = tyro.cli(ViewConfig, args=argv)
    path = cfg.dataset or str(ds.default_split(cfg.split))
    env = ObjectNavEnv(dataset_path=path, camera=cfg.camera)
    agent = make_agent(cfg.agent, env)
    obs, _ = env.reset(seed=0, options={"episode_index": cfg.episode})
    agent.reset()
    frames, shown = [obs], obs
    info: dict[str, Any] = {}
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(agent.act(obs))
        frames.append(obs)
        if len(frames) - 1 == cfg.at_step:
            shown = obs
        done = terminated or truncated
    if cfg.at_step < 0 or cfg.at_step >= len(frames):
        shown = frames[-1]
    scene, ep = env.scene, env.episode
    assert scene is not None and ep is not None
    out = Path(cfg.out or f"runs/view/{cfg.split}_{cfg.episode}.png")
    out.parent.mkdir(parents=True, exist_ok=True)
    m = info.get("metrics", {})
    title = (
        f"{scene.house.scene_id} episode {ep.episode_id}: find {ep.object_category} "
        f"({cfg.agent}: success {m.get('success', 0):.0f}, SPL {m.get('spl', 0):.2f}, "
        f"{m.get('num_steps', 0)} steps)"
    )
    trajectory = [(r.x_m, r.y_m, r.yaw_rad) for r in env.trajectory]
    episode_figure(
        scene,
        ep.object_category,
        trajectory,
        shown["rgb"],
        shown["depth"],
        shown["semantic"],
        title,
        out,
    )
    written = [str(out)]
    if cfg.gallery:
        gallery = out.with_name(out.stem + "_gallery.png")
        gallery_figure(
            scene, env.renderer, gallery, f"{scene.house.scene_id}: one instance per category"
        )
        written.append(str(gallery))
    if cfg.video:
        video = out.with_suffix(".mp4")
        base = map_image(scene, ep.object_category)
        images = []
        for k, f in enumerate(frames):
            img = base.copy()
            draw_line(img, scene.house, [(p[0], p[1]) for p in trajectory[: k + 1]], (30, 60, 220))
            draw_pose(img, scene.house, *trajectory[min(k, len(trajectory) - 1)], (220, 30, 30))
            images.append(_video_frame(f, img))
        iio.imwrite(video, np.stack(images), fps=8, codec="libx264", macro_block_size=16)
        written.append(str(video))
    env.close()
    sys.stdout.write("wrote " + ", ".join(written) + "\n")
    return 0


def _video_frame(obs: dict[str, np.ndarray], map_img: np.ndarray) -> np.ndarray:
    """RGB | depth | semantic on top, the map below (at most 1.5x the image height), padded to 16."""
    top = np.concatenate(
        [obs["rgb"], colour_depth(obs["depth"]), colour_semantic(obs["semantic"])], axis=1
    )
    return stack_frame([top], map_img, fill=0)
