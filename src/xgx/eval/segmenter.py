"""`xgx segmenter eval`: per-category IoU / precision / recall on validation houses, and the
effect of learned vs ground-truth semantics on the last-mile benchmark.

1. Frames: `frames` (validation houses, never seen in training) rendered at the checkpoint's
   training resolution; scores from the pixel confusion matrix (`scores`), with the segmenter's
   confidence threshold applied (low-confidence pixels count as "other").
2. Last mile: `lastmile_episodes` episodes from `make_episodes("val", houses, per_house,
   SamplingRules(last_mile=True))` (starts 1.2-2.5 m from a goal, goal in view, checked by
   rendering at the same resolution), each run twice with the same `exploit_lastmile` agent:
   goal mask from the ground-truth pass-through and from the learned segmenter. The camera is
   the segmenter's training resolution (HFOV 79 deg, 0.88 m). Success / SPL with 95% CIs
   (`xgx.eval.objectnav.summarize`) and the paired outcome counts.
3. A PNG of validation frames: RGB | ground truth | prediction.

Writes `out` (JSON, with the exact command), per-episode records next to it
(`*_lastmile_episodes.jsonl.gz`) and `examples_png`.
"""

from __future__ import annotations

import gzip
import json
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
from xgx.envs.objectnav.frames import FrameConfig, Frames, load_or_render
from xgx.envs.objectnav.house import GENERATOR_VERSION
from xgx.perception.labels import CLASS_NAMES
from xgx.perception.scores import evaluate_frames, json_safe
from xgx.perception.segmenter import (
    GroundTruthSegmenter,
    LearnedSegmenter,
    Segmenter,
    load_checkpoint,
)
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
    """validation frames (width / height are replaced by the checkpoint's)"""
    lastmile_episodes: int = 200
    """last-mile episodes, each run with ground-truth and learned semantics (0: skip)"""
    lastmile_houses: int = 50
    """validation houses the last-mile episodes are drawn from"""
    lastmile_seed: int = 0
    """episode sampling seed"""
    exploit_rules: str = "default"
    """the last-mile agent's exploit rules: 'default' or 'paper'
    (`xgx.exploit.module.exploit_config`)"""
    examples: int = 6
    """validation frames in the PNG"""
    examples_png: str | None = "results/objectnav/segmenter_examples.png"
    """PNG of RGB | ground truth | prediction (none: skip)"""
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
    segmenter = LearnedSegmenter.from_checkpoint(
        cfg.checkpoint, cfg.threshold, cfg.min_component_pixels, cfg.device
    )
    frames_cfg = replace(cfg.frames, width=width, height=height)
    frames = load_or_render(frames_cfg, cfg.progress)
    ev = evaluate_frames(segmenter, frames)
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
        },
        "threshold": cfg.threshold,
        "min_component_pixels": cfg.min_component_pixels,
        "val_frames": {**asdict(frames_cfg), "num_frames": len(frames)},
        "per_category": {n: ev["per_class"][n] for n in CLASS_NAMES[1:]},
        "other": ev["per_class"]["other"],
        "miou": ev["miou"],
        "pixel_accuracy": ev["pixel_accuracy"],
        "confusion": {"rows_true_cols_pred": list(CLASS_NAMES), "counts": ev["confusion"]},
    }
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if cfg.examples_png and cfg.examples > 0:
        index = pick_examples(frames, cfg.examples)
        part = frames.subset(np.array(index))
        pred = segmenter.predict_batch(part.rgb, part.depth_m.astype(np.float32))
        title = f"validation houses, {width}x{height}, threshold {cfg.threshold}"
        write_examples(Path(cfg.examples_png), frames, index, pred, title)
        result["examples_png"] = cfg.examples_png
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
    if "lastmile" in result:
        lm = result["lastmile"]
        print(
            f"last mile ({lm['episodes']} episodes, {lm['camera']}): success ground truth "
            f"{lm['ground_truth']['success']:.3f} vs learned {lm['learned']['success']:.3f}"
        )
    print(f"wrote {out}")
    return 0
