"""`xgx segmenter calibrate`: fit a segmenter's probability calibration (a temperature and one
bias per class, `xgx.perception.calibration`) on held-out training-house frames, report it, and
with `--write` record it in the checkpoint.

Frames: by default the sampler of the checkpoint's own validation frames (`val_frames`: views
the way agents see them), on training houses its training frames do not include (`frames`'
split, `first_house` and `seed` here; an overlap with the checkpoint's training houses is
refused). Validation houses stay for choices and reports, not for fitting. The fit runs on
`pixels` pixels drawn uniformly (seeded) from all frames' pixels, so "other" keeps its share.

The JSON (`out`) holds the command, the checkpoint's sha256 before and after, the frames, the
fitted temperature and biases (by class name), and on all the calibration frames before and
after: the negative log-likelihood of the fitting pixels, the mIoU and per-class IoU at
`threshold`, and the reliability curves' calibration errors (`scores.calibration_frames`).
Recording a calibration drops the checkpoint's operating point (chosen for other
probabilities): `benchmarks/segmenter.sh operating-point` chooses a new one.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import torch
import tyro

from xgx.envs.objectnav.frames import FrameConfig, Frames, load_or_render
from xgx.perception.calibration import IDENTITY, Calibration, fit, nll, write_calibration
from xgx.perception.labels import CLASS_NAMES, NUM_CLASSES, to_class
from xgx.perception.scores import calibration_frames, evaluate_frames, json_safe
from xgx.perception.segmenter import LearnedSegmenter, load_checkpoint, to_tensors
from xgx.utils.checkpoint import CheckpointError
from xgx.utils.config import from_dict
from xgx.utils.hashing import file_sha256


def calibration_frames_default() -> FrameConfig:
    return FrameConfig(split="train", first_house=1000, houses=100, frames_per_house=20, seed=2)


@dataclass
class CalibrateConfig:
    """Fit a segmenter's temperature and class biases on held-out training-house frames."""

    checkpoint: str
    """segmenter checkpoint (an export or a training checkpoint)"""
    frames: FrameConfig = field(default_factory=calibration_frames_default)
    """where the frames come from: its split, first_house, houses, frames_per_house and seed
    (the sampler's other settings are the checkpoint's val_frames', the resolution its training
    frames')"""
    pixels: int = 2_000_000
    """pixels drawn from the frames for the fit"""
    seed: int = 0
    """seed of the pixel draw"""
    threshold: float = 0.5
    """confidence threshold of the reported IoU"""
    write: bool = False
    """record the fitted calibration in the checkpoint (dropping its operating point)"""
    out: str | None = None
    """output JSON (none: print only)"""
    torch_threads: int = 1
    """torch CPU threads"""
    progress: bool = True
    """progress bars on stderr"""


def held_out_frames(cfg: CalibrateConfig, ckpt: dict[str, Any]) -> FrameConfig:
    """The checkpoint's validation sampler on `cfg.frames`' houses, at the resolution it
    trained on; ValueError if those houses overlap its training frames'."""
    config = ckpt["config"]
    val = from_dict(FrameConfig, config["val_frames"], "val_frames")
    train = from_dict(FrameConfig, config["frames"], "frames")
    want = cfg.frames
    frames = replace(
        val,
        split=want.split,
        first_house=want.first,
        houses=want.houses,
        frames_per_house=want.frames_per_house,
        seed=want.seed,
        width=train.width,
        height=train.height,
    )
    if frames.first < train.first + train.houses and train.first < frames.first + frames.houses:
        raise ValueError(
            f"calibration houses {frames.first}-{frames.first + frames.houses - 1} overlap the "
            f"checkpoint's training houses {train.first}-{train.first + train.houses - 1}"
        )
    return frames


@torch.no_grad()
def pixel_logits(
    seg: LearnedSegmenter, frames: Frames, count: int, seed: int, batch: int = 32
) -> tuple[torch.Tensor, torch.Tensor]:
    """(count, NUM_CLASSES) raw logits and (count,) classes of pixels drawn uniformly, without
    replacement, from all of `frames`' pixels (frames at the network's resolution)."""
    n, h, w = frames.semantic.shape
    total = n * h * w
    rng = np.random.default_rng(seed)
    chosen = np.sort(rng.choice(total, size=min(count, total), replace=False))
    frame_of = chosen // (h * w)
    logits, labels = [], []
    for k in range(0, n, batch):
        lo, hi = np.searchsorted(frame_of, [k, k + batch])
        if lo == hi:
            continue
        rgb, depth = to_tensors(frames.rgb[k : k + batch], frames.depth_m[k : k + batch])
        out = seg.model(rgb, depth).permute(0, 2, 3, 1).reshape(-1, NUM_CLASSES)
        local = torch.as_tensor(chosen[lo:hi] - k * h * w)
        logits.append(out[local])
        cls = to_class(frames.semantic[k : k + batch]).reshape(-1)
        labels.append(torch.as_tensor(cls[chosen[lo:hi] - k * h * w], dtype=torch.long))
    return torch.cat(logits), torch.cat(labels)


def readings(seg: LearnedSegmenter, frames: Frames) -> dict[str, Any]:
    """mIoU, per-class IoU and the reliability curves' errors of `seg` on `frames`."""
    ev = evaluate_frames(seg, frames)
    cal = calibration_frames(seg, frames)
    return {
        "miou": ev["miou"],
        "iou": {name: ev["per_class"][name]["iou"] for name in CLASS_NAMES},
        "ece": {k: cal[k]["ece"] for k in ("top_label", "top_label_objects", "goal_probability")},
    }


def calibrate(cfg: CalibrateConfig, argv: list[str]) -> dict[str, Any]:
    ckpt = load_checkpoint(cfg.checkpoint)
    frames_cfg = held_out_frames(cfg, ckpt)
    frames = load_or_render(frames_cfg, cfg.progress)
    # the trace gives the network's logits bit for bit (ONNX Runtime's differ by ~1e-5), so a
    # fit repeated on the same frames gives the same calibration
    seg = LearnedSegmenter.from_checkpoint(
        cfg.checkpoint, threshold=cfg.threshold, runtime="torchscript"
    )
    seg.calibration = None  # fit on the raw network, whatever the file records
    logits, labels = pixel_logits(seg, frames, cfg.pixels, cfg.seed)
    fitted = fit(logits, labels)
    before = readings(seg, frames)
    seg.calibration = fitted
    after = readings(seg, frames)
    sha_before = file_sha256(cfg.checkpoint)
    result: dict[str, Any] = {
        "command": "xgx segmenter calibrate " + " ".join(argv),
        "checkpoint": cfg.checkpoint,
        "checkpoint_sha256_before": sha_before,
        "frames": {**asdict(frames_cfg), "num_frames": len(frames)},
        "pixels": len(labels),
        "temperature": fitted.temperature,
        "class_bias": dict(zip(CLASS_NAMES, fitted.class_bias, strict=True)),
        "nll": {"before": nll(logits, labels, IDENTITY), "after": nll(logits, labels, fitted)},
        "threshold": cfg.threshold,
        "before": before,
        "after": after,
        "written": cfg.write,
    }
    if cfg.write:
        provenance = {
            "fitted_on": result["frames"],
            "pixels": result["pixels"],
            "command": result["command"],
        }
        result["dropped_operating_point"] = write_calibration(cfg.checkpoint, fitted, provenance)
        result["checkpoint_sha256"] = file_sha256(cfg.checkpoint)
    return result


def summary_line(result: dict[str, Any]) -> str:
    b, a = result["before"], result["after"]
    cal = Calibration(result["temperature"], tuple(result["class_bias"].values()))
    return (
        f"temperature {cal.temperature:.3f}; nll {result['nll']['before']:.4f} -> "
        f"{result['nll']['after']:.4f}; mIoU {b['miou']:.3f} -> {a['miou']:.3f}; object-pixel "
        f"ECE {b['ece']['top_label_objects']:.3f} -> {a['ece']['top_label_objects']:.3f}"
    )


def main(argv: list[str]) -> int:
    cfg = tyro.cli(CalibrateConfig, args=argv)
    torch.set_num_threads(cfg.torch_threads)
    t0 = time.perf_counter()
    try:
        result = calibrate(cfg, argv)
    except (CheckpointError, ValueError) as exc:
        print(f"xgx segmenter calibrate: {exc}", file=sys.stderr)
        return 1
    result["seconds"] = round(time.perf_counter() - t0, 1)
    print(summary_line(result))
    if result.get("dropped_operating_point"):
        print(f"{cfg.checkpoint}: operating point dropped (choose one for these probabilities)")
    if cfg.out:
        with open(cfg.out, "w") as f:
            f.write(json.dumps(json_safe(result), indent=2) + "\n")
        print(f"wrote {cfg.out}")
    return 0
