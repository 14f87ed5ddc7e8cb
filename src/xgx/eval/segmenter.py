"""`xgx segmenter eval`: per-category IoU / precision / recall on validation houses, and the
effect of learned vs ground-truth semantics on the last-mile benchmark.

1. Frames: `frames` (validation houses, never seen in training) rendered at the checkpoint's
   training resolution (or `camera`'s); scores from the pixel confusion matrix (`scores`), with
   the segmenter's confidence threshold applied (low-confidence pixels count as "other").
2. Last mile: `lastmile_episodes` episodes from `make_episodes("val", houses, per_house,
   SamplingRules(last_mile=True))` (starts 1.2-2.5 m from a goal, goal in view, checked by
   rendering at the same resolution), each run twice with the same `exploit_lastmile` agent:
   goal mask from the ground-truth pass-through and from the learned segmenter. The camera is
   the segmenter's training resolution, or `camera` (HFOV 79 deg, 0.88 m). Success / SPL with
   95% CIs (`xgx.eval.objectnav.summarize`) and the paired outcome counts.
3. A PNG of validation frames: RGB | ground truth | prediction.
4. Calibration of the network's softmax on the same frames (`scores.calibration_frames`: the
   reliability curves and ECE of the top label, on all pixels and on the object pixels, and of
   the goal probability), and a PNG of them (`reliability_png`); the mIoU per view kind and,
   for the views aimed at a goal object, per distance bin (`miou_by_view`).
5. Inference time: `predict` on one frame at a time (the frames above, in turn), `torch_threads`
   threads, after a warm-up: the wall time's median, 10th and 90th percentiles over
   `inference_runs` runs, and the thread's CPU time (what the frame costs one core; its median
   is held against `inference_budget_ms`), with the machine's load average (on a shared
   machine the wall time also holds the waits for the other processes).

`--frames-from-checkpoint` evaluates on the frames the checkpoint validated on during training
(its `val_frames`: sampled as its training frames were, in validation houses). `--camera 640x480`
renders the frames and the last mile at another camera (the paper's, a robot's) instead of the
training resolution; the network sees each frame resized to its input, as at inference.

Writes `out` (JSON, with the exact command), per-episode records next to it
(`*_lastmile_episodes.jsonl.gz`), `examples_png` and `reliability_png`.
"""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import time
from collections import Counter
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch
import tyro
from rich.console import Console
from rich.progress import Progress

from xgx.agents.composite import with_segmenter
from xgx.envs.objectnav.frames import GOAL, VIEW_KINDS, FrameConfig, Frames, load_or_render
from xgx.envs.objectnav.house import GENERATOR_VERSION
from xgx.perception.labels import CLASS_NAMES
from xgx.perception.scores import calibration_frames, evaluate_frames, json_safe
from xgx.perception.segmenter import (
    GroundTruthSegmenter,
    LearnedSegmenter,
    Segmenter,
    load_checkpoint,
)
from xgx.task.camera import resolution_of
from xgx.utils.config import from_dict
from xgx.utils.device import Device, resolve_device
from xgx.utils.hashing import file_sha256

PALETTE = np.array(
    [
        [40, 40, 40],  # other
        [230, 159, 0],  # chair
        [86, 180, 233],  # bed
        [0, 158, 115],  # plant
        [240, 228, 66],  # toilet
        [213, 94, 0],  # tv_monitor
        [204, 121, 167],  # sofa
    ],
    np.uint8,
)
"""RGB colour of each network class (Okabe-Ito, colour-blind safe)."""


def eval_frames_default() -> FrameConfig:
    return FrameConfig(split="val", houses=50, frames_per_house=12, seed=2)


@dataclass
class SegmenterEvalConfig:
    """Evaluate a segmenter checkpoint on validation houses and on the last-mile benchmark."""

    checkpoint: str
    """segmenter checkpoint (latest.pt of a `xgx segmenter train` run)"""
    threshold: float = 0.5
    """confidence threshold: pixels whose top class probability is lower become -1"""
    min_component_pixels: int = 0
    """drop predicted regions smaller than this many pixels (0: keep all)"""
    frames: FrameConfig = field(default_factory=eval_frames_default)
    """validation frames (width / height are replaced by `camera`'s)"""
    camera: str | None = None
    """the frames' and the last mile's camera: a preset or WxH (`xgx.task.camera`; 640x480 is
    the paper's), each frame resized to the network's input as at inference; None: the
    network's input size (its training frames')"""
    frames_from_checkpoint: bool = False
    """evaluate on the checkpoint's own validation frames (its `val_frames`) instead"""
    lastmile_episodes: int = 200
    """last-mile episodes, each run with ground-truth and learned semantics (0: skip)"""
    lastmile_houses: int = 50
    """validation houses the last-mile episodes are drawn from"""
    lastmile_seed: int = 0
    """episode sampling seed"""
    exploit_rules: str = "default"
    """the last-mile agent's exploit rules: 'default', 'paper' or 'clear_line'
    (`xgx.exploit.module.exploit_config`)"""
    examples: int = 6
    """validation frames in the PNG"""
    examples_png: str | None = "results/objectnav/segmenter_examples.png"
    """PNG of RGB | ground truth | prediction (none: skip)"""
    reliability_bins: int = 15
    """confidence bins of the reliability curves (Guo et al. 2017 use 15)"""
    reliability_png: str | None = None
    """PNG of the reliability curves (none: skip; the JSON holds them either way)"""
    inference_runs: int = 300
    """single-frame `predict` calls timed (0: skip)"""
    inference_budget_ms: float = 5.0
    """the per-frame budget the median CPU time is held against"""
    out: str = "results/objectnav/segmenter.json"
    """output JSON"""
    torch_threads: int = 1
    """torch CPU threads"""
    device: Device = "auto"
    """where the network runs: auto (CUDA when present), cpu or cuda"""
    progress: bool = True
    """progress bars on stderr"""


def colorize(semantic: np.ndarray) -> np.ndarray:
    """Category ids (H, W) -> uint8 (H, W, 3) with `PALETTE`."""
    return PALETTE[np.asarray(semantic) + 1]


def pick_examples(frames: Frames, n: int) -> list[int]:
    """Frames showing as many categories as possible: per category in turn, the frame where it
    covers the most pixels (not yet taken)."""
    picked: list[int] = []
    counts = np.stack(
        [(frames.semantic == c).reshape(len(frames), -1).sum(1) for c in range(6)], axis=1
    )
    for k in range(n):
        c = k % 6
        order = [int(i) for i in np.argsort(-counts[:, c]) if int(i) not in picked]
        if order:
            picked.append(order[0])
    return picked


def write_examples(
    path: Path, frames: Frames, index: list[int], pred: np.ndarray, title: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(len(index), 3, figsize=(7.5, 2.5 * len(index)), squeeze=False)
    for row, (i, p) in enumerate(zip(index, pred, strict=True)):
        for col, (img, name) in enumerate(
            (
                (frames.rgb[i], "RGB"),
                (colorize(frames.semantic[i]), "ground truth"),
                (colorize(p), "prediction"),
            )
        ):
            ax = axes[row, col]
            ax.imshow(img, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(name, fontsize=10)
        axes[row, 0].set_ylabel(f"house {int(frames.house[i])}", fontsize=8)
    handles = [Patch(color=PALETTE[k] / 255, label=n) for k, n in enumerate(CLASS_NAMES)]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_reliability(path: Path, calibration: dict[str, Any], title: str) -> None:
    """Reliability diagrams (accuracy against mean confidence per bin, the diagonal is perfect
    calibration) over the share of pixels in each bin, for each curve of `calibration`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ("top_label", "top_label_objects", "goal_probability")
    fig, axes = plt.subplots(
        2, len(names), figsize=(12, 6), sharex=True, gridspec_kw={"height_ratios": (3, 1)}
    )
    for col, name in enumerate(names):
        curve = calibration[name]
        lo = np.array([b["lo"] for b in curve["bins"]])
        width = 1.0 / len(lo)
        acc = np.array([b["accuracy"] for b in curve["bins"]], np.float64)
        conf = np.array([b["confidence"] for b in curve["bins"]], np.float64)
        frac = np.array([b["fraction"] for b in curve["bins"]], np.float64)
        top, bottom = axes[0, col], axes[1, col]
        top.bar(lo, np.nan_to_num(acc), width, align="edge", color="#56B4E9", label="accuracy")
        top.plot(conf, acc, "o", color="#D55E00", markersize=3, label="(mean confidence, accuracy)")
        top.plot([0, 1], [0, 1], "k--", linewidth=1)
        top.set_ylim(0, 1)
        top.set_title(f"{name.replace('_', ' ')}: ECE {curve['ece']:.3f}", fontsize=10)
        top.legend(fontsize=8, loc="upper left")
        bottom.bar(lo, np.nan_to_num(frac), width, align="edge", color="#999999")
        bottom.set_yscale("log")
        bottom.set_xlabel("confidence")
        bottom.set_ylabel("pixels (share)", fontsize=8)
    axes[0, 0].set_ylabel("accuracy")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def miou_by_view(segmenter: LearnedSegmenter, frames: Frames, cfg: FrameConfig) -> dict[str, Any]:
    """mIoU of the frames of each view kind (`VIEW_KINDS`), and mIoU and per-category IoU of the
    goal views in each distance bin of the sampler (`cfg.distance_bins`, or 4 when it has none)."""
    by_view = {}
    for k, name in enumerate(VIEW_KINDS):
        index = np.flatnonzero(frames.view == k)
        if len(index):
            ev = evaluate_frames(segmenter, frames.subset(index))
            by_view[name] = {"frames": len(index), "miou": ev["miou"]}
    goal = np.flatnonzero(frames.view == GOAL)
    edges = np.linspace(*cfg.distance_m, (cfg.distance_bins or 4) + 1)
    by_distance = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        d = frames.distance_m[goal]
        index = goal[(d >= lo) & (d < hi) if hi < edges[-1] else (d >= lo)]
        row: dict[str, Any] = {"lo_m": round(float(lo), 3), "hi_m": round(float(hi), 3)}
        row["frames"] = len(index)
        if len(index):
            ev = evaluate_frames(segmenter, frames.subset(index))
            row["miou"] = ev["miou"]
            row["iou"] = {n: ev["per_class"][n]["iou"] for n in CLASS_NAMES[1:]}
        by_distance.append(row)
    return {"view": by_view, "goal_distance": by_distance}


def predict_times(
    segmenter: LearnedSegmenter, rgb: np.ndarray, depth_m: np.ndarray, runs: int, warmup: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """float (runs,) twice: the wall time and the calling thread's CPU time (ms) of
    `segmenter.predict` on single frames, frame k of `rgb` uint8 (N, H, W, 3) and `depth_m`
    (N, H, W) in turn, after `warmup` calls. With one torch thread the CPU time is what a frame
    costs one core; the wall time adds the waits for other processes on a shared machine."""
    wall, cpu = np.empty(runs), np.empty(runs)
    for k in range(warmup + runs):
        i = k % len(rgb)
        frame, depth = rgb[i], np.asarray(depth_m[i], np.float32)
        t0, c0 = time.perf_counter(), time.thread_time()
        segmenter.predict(frame, depth)
        if k >= warmup:
            cpu[k - warmup] = 1e3 * (time.thread_time() - c0)
            wall[k - warmup] = 1e3 * (time.perf_counter() - t0)
    return wall, cpu


def timing_summary(wall_ms: np.ndarray, cpu_ms: np.ndarray, budget_ms: float) -> dict[str, Any]:
    """Median, p10, p90 and mean of the wall times (ms), the median and p10 of the CPU times,
    torch's thread count, and whether the median CPU time is within `budget_ms`."""
    w, c = np.asarray(wall_ms), np.asarray(cpu_ms)
    out: dict[str, Any] = {"runs": len(w)}
    for name, value in (
        ("median_ms", np.median(w)),
        ("p10_ms", np.percentile(w, 10)),
        ("p90_ms", np.percentile(w, 90)),
        ("mean_ms", w.mean()),
        ("cpu_median_ms", np.median(c)),
        ("cpu_p10_ms", np.percentile(c, 10)),
    ):
        out[name] = round(float(value), 3)
    out["torch_threads"] = torch.get_num_threads()
    out["budget_ms"] = budget_ms
    out["within_budget"] = out["cpu_median_ms"] <= budget_ms
    return out


def inference_ms(
    segmenter: LearnedSegmenter, frames: Frames, runs: int, budget_ms: float
) -> dict[str, Any]:
    """`timing_summary` of `predict_times` on `frames`, with the frame size and the load average
    before and after (other processes on the machine lengthen the wall times)."""
    before = os.getloadavg()
    wall, cpu = predict_times(segmenter, frames.rgb, frames.depth_m, runs)
    return {
        **timing_summary(wall, cpu, budget_ms),
        "frame": f"{frames.rgb.shape[2]}x{frames.rgb.shape[1]}",
        "load_average_before": [round(v, 2) for v in before],
        "load_average_after": [round(v, 2) for v in os.getloadavg()],
    }


def failure_modes(records: list[dict[str, Any]]) -> dict[str, int]:
    """How the failed episodes ended: an early STOP (within 3 steps), a STOP near the goal
    (within 0.5 m of a view point), or the step limit."""
    failed = [r for r in records if not r["success"]]
    return {
        "failed": len(failed),
        "stopped_within_3_steps": sum(r["num_steps"] <= 3 for r in failed),
        "ended_within_0.5m_of_a_view_point": sum(r["distance_to_goal"] <= 0.5 for r in failed),
        "hit_the_step_limit": sum(r["num_steps"] >= 500 for r in failed),
    }


def _advance(bar: Progress, task: Any, _record: object) -> None:
    bar.advance(task)


def lastmile_comparison(
    cfg: SegmenterEvalConfig, learned: LearnedSegmenter, width: int, height: int
) -> tuple[dict[str, Any], dict[str, list[dict[str, Any]]]]:
    """Success / SPL of `exploit_lastmile` with ground-truth vs learned goal masks."""
    from xgx.agents.composite import exploit_lastmile
    from xgx.envs.objectnav import dataset as ds
    from xgx.envs.objectnav.env import ObjectNavEnv
    from xgx.envs.objectnav.render import HouseRenderer
    from xgx.eval.objectnav import evaluate, summarize
    from xgx.task.camera import Camera

    camera = Camera(width=width, height=height)
    per_house = -(-cfg.lastmile_episodes // cfg.lastmile_houses)
    rules = ds.SamplingRules(last_mile=True)
    renderer = HouseRenderer(camera)
    episodes, _ = ds.make_episodes(
        "val", cfg.lastmile_houses, per_house, rules, cfg.lastmile_seed, renderer=renderer
    )
    renderer.close()
    episodes = episodes[: cfg.lastmile_episodes]
    env = ObjectNavEnv(episodes=episodes, camera=camera)
    env.reset(seed=0)
    records: dict[str, list[dict[str, Any]]] = {}
    stats: dict[str, dict[str, int]] = {}
    segmenters: dict[str, Segmenter] = {
        "ground_truth": GroundTruthSegmenter(env),
        "learned": learned,
    }
    for name, segmenter in segmenters.items():
        agent = with_segmenter(exploit_lastmile(env, exploit_rules=cfg.exploit_rules), segmenter)
        with Progress(
            console=Console(stderr=True), transient=True, disable=not cfg.progress
        ) as bar:
            task = bar.add_task(f"last mile, {name} semantics", total=len(episodes))
            records[name] = evaluate(
                env, agent, list(range(len(episodes))), partial(_advance, bar, task)
            )
        stats[name] = dict(Counter(agent.stats))
    env.close()
    gt = [bool(r["success"]) for r in records["ground_truth"]]
    le = [bool(r["success"]) for r in records["learned"]]
    per_category: dict[str, dict[str, float]] = {}
    for cat in sorted({e.object_category for e in episodes}):
        idx = [i for i, e in enumerate(episodes) if e.object_category == cat]
        per_category[cat] = {
            "episodes": len(idx),
            "success_ground_truth": float(np.mean([gt[i] for i in idx])),
            "success_learned": float(np.mean([le[i] for i in idx])),
        }
    keep = ("episodes", "success", "success_ci95", "spl", "spl_ci95", "soft_spl", "num_steps")
    out = {
        "camera": f"{width}x{height}",
        "episodes": len(episodes),
        "episodes_made_by": (
            f"make_episodes('val', {cfg.lastmile_houses}, {per_house}, "
            f"SamplingRules(last_mile=True), seed={cfg.lastmile_seed}, renderer={width}x{height})"
            f"[:{cfg.lastmile_episodes}]"
        ),
        "agent": "exploit_lastmile (ScanExplorer + switch + exploit module), "
        f"exploit_rules={cfg.exploit_rules}",
        "ground_truth": {k: v for k, v in summarize(records["ground_truth"]).items() if k in keep},
        "learned": {k: v for k, v in summarize(records["learned"]).items() if k in keep},
        "paired": {
            "both_succeed": sum(g and lr for g, lr in zip(gt, le, strict=True)),
            "only_ground_truth_succeeds": sum(g and not lr for g, lr in zip(gt, le, strict=True)),
            "only_learned_succeeds": sum(lr and not g for g, lr in zip(gt, le, strict=True)),
            "both_fail": sum(not g and not lr for g, lr in zip(gt, le, strict=True)),
        },
        "failures": {name: failure_modes(rs) for name, rs in records.items()},
        "phase_steps": stats,
        "per_category": per_category,
    }
    return out, records


def _git_head() -> str | None:
    """The commit the evaluated code came from (uncommitted changes are not recorded)."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        )
    except OSError:
        return None
    return out.stdout.strip() or None


def main(argv: list[str]) -> int:
    cfg = tyro.cli(SegmenterEvalConfig, args=argv)
    torch.set_num_threads(cfg.torch_threads)
    resolve_device(cfg.device)  # a missing GPU is one line, before anything is rendered
    t0 = time.perf_counter()
    ckpt = load_checkpoint(cfg.checkpoint)
    train_frames = ckpt["config"]["frames"]
    width, height = int(train_frames["width"]), int(train_frames["height"])
    if cfg.camera is not None:
        width, height = resolution_of(cfg.camera)
    segmenter = LearnedSegmenter.from_checkpoint(
        cfg.checkpoint, cfg.threshold, cfg.min_component_pixels, cfg.device
    )
    frames_cfg = cfg.frames
    if cfg.frames_from_checkpoint:
        frames_cfg = from_dict(FrameConfig, ckpt["config"]["val_frames"], "val_frames")
    frames_cfg = replace(frames_cfg, width=width, height=height)
    frames = load_or_render(frames_cfg, cfg.progress)
    ev = evaluate_frames(segmenter, frames)
    calibration = calibration_frames(segmenter, frames, cfg.reliability_bins)
    breakdown = miou_by_view(segmenter, frames, frames_cfg)
    result: dict[str, Any] = {
        "command": "xgx segmenter eval " + " ".join(argv),
        "checkpoint": cfg.checkpoint,
        "checkpoint_sha256": file_sha256(cfg.checkpoint),
        "git_head": _git_head(),
        "generator_version": GENERATOR_VERSION,
        "training": {
            "step": int(ckpt["step"]),
            "generator_version": ckpt.get("generator_version"),
            "train_seconds": round(float(ckpt["train_seconds"]), 1),
            "frames": train_frames,
            "num_frames": int(train_frames["houses"]) * int(train_frames["frames_per_house"]),
            "model": ckpt["config"]["model"],
            "optim": ckpt["config"]["optim"],
            "augment": ckpt["config"].get("augment"),
        },
        "probability_calibration": ckpt.get("calibration"),
        "threshold": cfg.threshold,
        "min_component_pixels": cfg.min_component_pixels,
        "camera": f"{width}x{height}",
        "val_frames": {**asdict(frames_cfg), "num_frames": len(frames)},
        "per_category": {n: ev["per_class"][n] for n in CLASS_NAMES[1:]},
        "other": ev["per_class"]["other"],
        "miou": ev["miou"],
        "pixel_accuracy": ev["pixel_accuracy"],
        "confusion": {"rows_true_cols_pred": list(CLASS_NAMES), "counts": ev["confusion"]},
        "by_view": breakdown,
        "calibration": calibration,
    }
    if cfg.inference_runs > 0:
        result["inference"] = inference_ms(
            segmenter, frames, cfg.inference_runs, cfg.inference_budget_ms
        )
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if cfg.examples_png and cfg.examples > 0:
        index = pick_examples(frames, cfg.examples)
        part = frames.subset(np.array(index))
        pred = segmenter.predict_batch(part.rgb, part.depth_m.astype(np.float32))
        title = f"validation houses, {width}x{height}, threshold {cfg.threshold}"
        write_examples(Path(cfg.examples_png), frames, index, pred, title)
        result["examples_png"] = cfg.examples_png
    if cfg.reliability_png:
        probs = "softmax" if segmenter.calibration is None else "calibrated softmax"
        title = (
            f"validation houses, {len(frames)} frames {width}x{height}, {probs} before threshold"
        )
        write_reliability(Path(cfg.reliability_png), calibration, title)
        result["reliability_png"] = cfg.reliability_png
    if cfg.lastmile_episodes > 0:
        result["lastmile"], records = lastmile_comparison(cfg, segmenter, width, height)
        episodes_path = out.with_name(out.stem + "_lastmile_episodes.jsonl.gz")
        with gzip.open(episodes_path, "wt") as f:
            for name, rs in records.items():
                for r in rs:
                    f.write(json.dumps({"semantics": name, **r}) + "\n")
        result["lastmile"]["records"] = str(episodes_path)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    out.write_text(json.dumps(json_safe(result), indent=2) + "\n")
    cats = ", ".join(f"{n} {result['per_category'][n]['iou']:.3f}" for n in CLASS_NAMES[1:])
    print(f"mIoU {result['miou']:.3f} ({cats})")
    ece = {k: calibration[k]["ece"] for k in ("top_label", "top_label_objects", "goal_probability")}
    print(
        f"ECE top label {ece['top_label']:.4f} (object pixels {ece['top_label_objects']:.4f}), "
        f"goal probability {ece['goal_probability']:.4f}"
    )
    if "inference" in result:
        inf = result["inference"]
        print(
            f"predict {inf['frame']} on {inf['torch_threads']} thread(s): median CPU time "
            f"{inf['cpu_median_ms']:.2f} ms (budget {inf['budget_ms']} ms), wall "
            f"{inf['median_ms']:.2f} ms at load average {inf['load_average_before']}"
        )
    if "lastmile" in result:
        lm = result["lastmile"]
        print(
            f"last mile ({lm['episodes']} episodes, {lm['camera']}): success ground truth "
            f"{lm['ground_truth']['success']:.3f} vs learned {lm['learned']['success']:.3f}"
        )
    print(f"wrote {out}")
    return 0
