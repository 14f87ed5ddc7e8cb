"""`xgx objectnav replay`: look at an evaluated episode, from the trace `xgx eval --trace` kept.

The episode is not re-run: the house is rebuilt from the record's dataset and every frame is
re-rendered at the traced pose (x_m, y_m, yaw_rad, tilt_rad), so what you see is exactly what
the agent saw, whatever its policy or random seed. Two files:
- `{stem}.png`: the top-down map with the trajectory coloured by phase (explore blue, exploit
  orange, fallback red, verify purple), start, end, and every phase switch; the goal distance
  over time (ground truth, and what the agent's switch measured) against the switch distance;
  the explorer's action distribution over time with the executed actions; the failure class in
  the title.
- `{stem}.mp4` (`--video`): per step, RGB with a border in the phase colour | depth | the goal
  mask (ground truth) over RGB, the map with the trajectory so far, and the explorer's action
  distribution as bars.
Map axes as `xgx.eval.viewer.episode` (x east, y north, metres).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tyro

from xgx.eval.failures import classify
from xgx.eval.trace import EpisodeTrace
from xgx.eval.viewer.draw import colour_depth, draw_line, draw_pose, map_image, stack_frame
from xgx.exploit.handover import DEFAULT_DELTA_M
from xgx.task.spec import ACTION_NAMES, CATEGORY_ID

PHASE_RGB = {
    "explore": (40, 90, 220),
    "exploit": (245, 140, 20),
    "fallback": (220, 30, 30),
    "verify": (150, 60, 200),
}
ACTION_RGB = np.array(
    [(30, 30, 30), (60, 170, 75), (67, 99, 216), (145, 30, 180), (200, 200, 60), (120, 120, 120)],
    np.uint8,
)


@dataclass
class ReplayConfig:
    """Replay an evaluated episode from its trace: a summary PNG and optionally an MP4."""

    records: str
    """episodes.jsonl written by `xgx eval --trace`"""
    episode: int = 0
    """which record: its line number in the file (0-based)"""
    dataset: str | None = None
    """episode file (default: the one named in summary.json beside the records)"""
    camera: str | None = None
    """camera preset (default: summary.json's)"""
    out: str | None = None
    """output path without suffix (default: beside the records, replay_{episode}_{class})"""
    video: bool = False
    """also write the MP4"""
    delta_m: float | None = None
    """switch distance drawn on the goal-distance plot (default: the evaluation's, from
    summary.json: its agent's `delta_m` option, else its hand-over preset's)"""


def switch_distance(summary: dict[str, Any], delta_m: float | None = None) -> tuple[float, str]:
    """(metres, what the switch measures) of the evaluation a summary.json describes: `delta_m`
    if given, else the agent's `delta_m` option, else the default of its hand-over preset
    (`xgx.exploit.handover`: the goal's z-depth <= 2.5 m for `xgx`, its range <= 5 m for
    `frontier`); a summary from before the presets were recorded: the paper's."""
    options = summary.get("agent_options") or {}
    preset = summary.get("handover") or options.get("handover") or "xgx"
    measure = "range" if preset == "frontier" else "z-depth"
    if delta_m is None:
        given = options.get("delta_m")
        delta_m = DEFAULT_DELTA_M.get(preset, 2.5) if given in (None, "none") else float(given)
    return float(delta_m), measure


def load_record(path: str | Path, line: int) -> dict[str, Any]:
    with open(path) as f:
        for k, text in enumerate(f):
            if k == line:
                record: dict[str, Any] = json.loads(text)
                if "trace" not in record:
                    raise ValueError(
                        f"{path}: record {line} has no trace; evaluate with `xgx eval --trace`"
                    )
                return record
    raise ValueError(f"{path} has no record {line}")


def switch_points(phases: list[str]) -> list[int]:
    """Steps whose phase differs from the previous step's (explore <-> exploit/fallback)."""
    return [
        t for t in range(1, len(phases)) if (phases[t] == "explore") != (phases[t - 1] == "explore")
    ]


def trajectory_map(scene: Any, category: str, trace: EpisodeTrace, upto: int | None = None) -> Any:
    """The map with the trajectory up to step `upto` (all by default) coloured by phase."""
    img = map_image(scene, category)
    house = scene.house
    n = len(trace.action) if upto is None else min(upto, len(trace.action))
    for t in range(n):
        a, b = trace.pose[t], trace.pose[t + 1]
        draw_line(img, house, [(a[0], a[1]), (b[0], b[1])], PHASE_RGB[trace.phase[t]], width=2)
    draw_pose(img, house, *trace.pose[0][:3], (20, 170, 20))
    draw_pose(img, house, *trace.pose[n][:3], (220, 30, 30))
    return img


def summary_figure(
    scene: Any,
    record: dict[str, Any],
    trace: EpisodeTrace,
    path: Path,
    delta_m: float,
    measure: str = "z-depth",
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    house = scene.house
    category = record["object_category"]
    fig = plt.figure(figsize=(15, 7.5), dpi=100)
    gs = fig.add_gridspec(2, 2, width_ratios=[1.3, 1])
    ax = fig.add_subplot(gs[:, 0])
    ax.imshow(trajectory_map(scene, category, trace), extent=(0, house.width_m, 0, house.depth_m))
    for t in switch_points(trace.phase):
        x, y = trace.pose[t][0], trace.pose[t][1]
        into = trace.phase[t] != "explore"
        ax.plot(x, y, marker="*" if into else "X", ms=14, color="gold" if into else "black")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    steps = np.arange(len(trace.action))
    handles = [
        matplotlib.lines.Line2D([], [], color=_hex(c), lw=3, label=p) for p, c in PHASE_RGB.items()
    ] + [
        matplotlib.lines.Line2D([], [], marker="*", ls="", color="gold", ms=12, label="switch in"),
        matplotlib.lines.Line2D([], [], marker="X", ls="", color="black", ms=9, label="back out"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(0, -0.07), ncol=5, fontsize=8)

    ad = fig.add_subplot(gs[0, 1])
    gt = np.array(trace.gt_goal_distance_m[:-1], float)
    ad.plot(steps, np.where(np.isfinite(gt), gt, np.nan), label="ground truth", color="green")
    if trace.perceived_goal_distance_m:
        seen = np.array(trace.perceived_goal_distance_m, float)
        ad.plot(
            steps,
            np.where(np.isfinite(seen), seen, np.nan),
            "--",
            label="agent's switch",
            color="k",
        )
    ad.axhline(delta_m, color="orange", lw=1, label=f"switch: goal {measure} <= {delta_m} m")
    _shade_phases(ad, trace.phase)
    ad.set_ylabel("goal distance (m)")
    ad.set_title("goal in view: distance (gaps: not in view)", fontsize=9)
    ad.legend(fontsize=8)

    ap = fig.add_subplot(gs[1, 1], sharex=ad)
    if trace.probs:
        probs = np.array(trace.probs, float)
        ap.stackplot(
            steps,
            probs.T,
            labels=ACTION_NAMES,
            colors=[c / 255 for c in ACTION_RGB.astype(float)],
            alpha=0.85,
        )
        ap.set_ylim(0, 1)
        ap.set_title("explorer's action distribution (ticks: executed action)", fontsize=9, pad=16)
    else:
        ap.set_title("executed actions (the agent has no action distribution)", fontsize=9, pad=16)
    ap.scatter(
        steps,
        np.full(len(steps), 1.04),
        c=[ACTION_RGB[a] / 255 for a in trace.action],
        marker="|",
        s=60,
        clip_on=False,
    )
    if trace.probs:
        ap.legend(fontsize=7, loc="lower left", ncol=3)
    ap.set_xlabel("step")
    m = record
    fig.suptitle(
        f"{m['scene_id']} episode {m['episode_id']}: find {category} - "
        f"{'success' if m['success'] else classify(m)}, SPL {m['spl']:.2f}, {m['num_steps']} steps",
        fontsize=11,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def _shade_phases(ax: Any, phases: list[str]) -> None:
    for t, p in enumerate(phases):
        if p != "explore":
            ax.axvspan(t - 0.5, t + 0.5, color=np.array(PHASE_RGB[p]) / 255, alpha=0.15, lw=0)


def video_frames(
    scene: Any, renderer: Any, record: dict[str, Any], trace: EpisodeTrace, scale: int = 2
) -> list[np.ndarray]:
    """One uint8 frame per observation (see the module docstring); camera images enlarged
    `scale` times (nearest neighbour)."""
    goal = CATEGORY_ID[record["object_category"]]
    frames = []
    labels: np.ndarray | None = None
    for t, (x, y, yaw, tilt) in enumerate(trace.pose):
        f = renderer.render(x, y, yaw, tilt)
        phase = trace.phase[min(t, len(trace.phase) - 1)]
        rgb = f.rgb.copy()
        rgb[:3], rgb[-3:], rgb[:, :3], rgb[:, -3:] = (PHASE_RGB[phase],) * 4
        mask = f.semantic == goal
        overlay = f.rgb.copy()
        overlay[mask] = (0.4 * overlay[mask] + 0.6 * np.array([120, 230, 120])).astype(np.uint8)
        top = np.concatenate([rgb, colour_depth(f.depth_m), overlay], axis=1)
        top = top.repeat(scale, axis=0).repeat(scale, axis=1)
        if labels is None:
            labels = _label_strip(top.shape[1])
        p = trace.probs[t] if t < len(trace.probs) else None
        bars = np.concatenate([_prob_bars(p, top.shape[1]), labels], axis=0)
        img = trajectory_map(scene, record["object_category"], trace, upto=t)
        frames.append(stack_frame([top, bars], img, fill=255))
    return frames


def _prob_bars(probs: list[float] | None, width: int, height: int = 40) -> np.ndarray:
    """The explorer's action distribution as one bar per action (full height = 1)."""
    out = np.full((height, width, 3), 255, np.uint8)
    if probs is None:
        return out
    slot = width // len(ACTION_NAMES)
    for k, p in enumerate(probs):
        h = int(round(p * (height - 2)))
        out[height - h :, k * slot + 4 : (k + 1) * slot - 4] = ACTION_RGB[k]
    return out


def _label_strip(width: int, height: int = 16) -> np.ndarray:
    """The action names under their bars (rendered once with matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(width / 100, height / 100), dpi=100)
    slot = 1 / len(ACTION_NAMES)
    for k, name in enumerate(ACTION_NAMES):
        fig.text((k + 0.5) * slot, 0.5, name, ha="center", va="center", fontsize=7)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]
    plt.close(fig)
    return img[:height, :width]


def main(argv: list[str]) -> int:
    from xgx.envs.objectnav.env import ObjectNavEnv

    cfg = tyro.cli(ReplayConfig, args=argv)
    record = load_record(cfg.records, cfg.episode)
    summary_path = Path(cfg.records).with_name("summary.json")
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    dataset = cfg.dataset or summary.get("dataset")
    camera = cfg.camera or summary.get("camera", "128")
    if dataset is None:
        raise ValueError(f"no summary.json beside {cfg.records}: pass --dataset")
    env = ObjectNavEnv(dataset_path=dataset, camera=camera, compute_coverage=False)
    env.reset(seed=0, options={"episode_index": int(record["episode_index"])})
    scene = env.scene
    assert scene is not None and env.episode is not None
    if env.episode.episode_id != record["episode_id"]:
        raise ValueError(
            f"record {cfg.episode} is episode {record['episode_id']} but index "
            f"{record['episode_index']} of {dataset} is {env.episode.episode_id}: another dataset?"
        )
    trace = EpisodeTrace.from_json(record["trace"])
    label = "success" if record["success"] else classify(record)
    stem = Path(cfg.out or Path(cfg.records).with_name(f"replay_{cfg.episode}_{label}"))
    stem.parent.mkdir(parents=True, exist_ok=True)
    png = stem.with_suffix(".png")
    summary_figure(scene, record, trace, png, *switch_distance(summary, cfg.delta_m))
    written = [str(png)]
    if cfg.video:
        import imageio.v3 as iio

        mp4 = stem.with_suffix(".mp4")
        frames = video_frames(scene, env.renderer, record, trace)
        iio.imwrite(mp4, np.stack(frames), fps=6, codec="libx264", macro_block_size=16)
        written.append(str(mp4))
    env.close()
    sys.stdout.write("wrote " + ", ".join(written) + "\n")
    return 0


__all__ = ["main", "switch_distance", "switch_points", "video_frames"]
