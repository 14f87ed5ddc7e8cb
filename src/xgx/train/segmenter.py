"""`xgx segmenter train`: train the RGB-D segmenter on frames rendered in training houses.

`train` is one top-to-bottom loop (CleanRL style): seed, frames, model, optimiser, then per
step: sample a batch (`augment`: random horizontal flip, colour jitter, RGB and depth noise,
depth holes), weighted cross-entropy, AdamW update, log; every `eval_every` steps the mIoU on
validation-house frames; every `checkpoint_every` steps (and at the end) a checkpoint. Class
weights are (median class frequency / class frequency) ** `class_weight_power` over the
training pixels (median-frequency balancing, as RedNet's training): "other" covers ~94% of the
pixels.

Augmentations are pure functions of a frame and the batch sampler's random stream (saved in
every checkpoint, so a resumed run draws what the straight one would): the flip moves the
labels with the pixels, everything else changes RGB or depth only. The depth noise is the
ObjectNav task's own (`xgx.envs.objectnav.noise.depth_noise`, Redwood's model with holes at
depth edges), the RGB noise too (`rgb_noise`); the depth holes are rectangles of zeros
(missing returns on dark or shiny surfaces).

`--config FILE.yaml` gives the defaults (configs/segmenter_agent_views.yaml: the recipe of
benchmarks/segmenter.sh's `recipe` stage), other flags override them.

Run folder `runs/segmenter__{exp}__{seed}__{time}/` (`xgx.utils.runs`): `config.yaml`,
TensorBoard events (`losses/…`, `train/…`, `eval/…`), `ckpt/ckpt_{step}.pt` and `latest.pt`
(model, optimiser, step, RNG states, config, version); an existing non-empty `--run-dir` is
refused without `--resume` or `--overwrite`. `--resume RUN_DIR` (or `--resume CKPT.pt`, or a
plain `--resume` with `--run-dir`) continues from that checkpoint with the config stored in it
(only `max_minutes`, `progress`, `device` and `torch_threads` come from the command line: where
and on how many cores it runs now), so a run goes on in pieces of at most `--max-minutes` (the
summary line says `finished` false until the last step).
`--init-from CKPT` starts a new run from another's weights (a longer schedule or more frames
after a finished run: configs/segmenter_agent_views_long.yaml), with a fresh optimiser and
schedule. `camera_frames` adds frames of another camera, resized to the network's input as
inference resizes them (`to_network_frames`): a network trained on square 128x128 frames sees a
640x480 frame squeezed (its 62.7-degree vertical field in rows that held 79 degrees), so it
learns that view too (configs/segmenter_cameras.yaml). SIGINT/SIGTERM save a checkpoint and
stop. Frames are cached under `data/segmenter/` keyed by their config.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
import tyro
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from xgx import __version__
from xgx.envs.objectnav.frames import FrameConfig, Frames, load_or_render
from xgx.envs.objectnav.house import GENERATOR_VERSION
from xgx.envs.objectnav.noise import DepthNoise, depth_noise, rgb_noise
from xgx.perception.labels import NUM_CLASSES, to_class
from xgx.perception.model import ModelConfig, RedNetLite, num_parameters
from xgx.perception.scores import evaluate_frames
from xgx.perception.segmenter import (
    LearnedSegmenter,
    load_checkpoint,
    model_config,
    to_network_input,
    to_tensors,
)
from xgx.utils.checkpoint import CheckpointError, checkpoint_state, set_rng_state
from xgx.utils.config import (
    RESUME_LATEST,
    ResumeArg,
    from_dict,
    load_yaml,
    require_positive,
    split_config_flag,
)
from xgx.utils.device import Device, resolve_device
from xgx.utils.hashing import file_sha256
from xgx.utils.procs import Interrupted, StopFlag, stop_on_signals
from xgx.utils.runlog import log_row
from xgx.utils.runs import RunDir

CHECKPOINT_VERSION = 1


@dataclass
class OptimConfig:
    """Optimisation."""

    steps: int = 2000
    """gradient steps"""
    batch_size: int = 16
    """frames per step"""
    lr: float = 2e-3
    """AdamW peak learning rate (linear warm-up, then cosine decay to 5%)"""
    warmup_steps: int = 100
    """linear warm-up steps"""
    weight_decay: float = 1e-4
    """AdamW weight decay"""
    class_weight_power: float = 0.5
    """cross-entropy class weights = (median freq / freq) ** power; 0 = unweighted"""


@dataclass
class AugmentConfig:
    """Training augmentations, each drawn per frame (0 or False: off)."""

    flip: bool = True
    """random horizontal flips (labels flip with the image)"""
    color_gain: float = 0.2
    """multiply each image's RGB channels by uniform(1 - gain, 1 + gain)"""
    brightness: float = 0.0
    """multiply the whole image by uniform(1 - b, 1 + b)"""
    contrast: float = 0.0
    """scale the image's deviation from its mean grey by uniform(1 - c, 1 + c)"""
    saturation: float = 0.0
    """scale each pixel's deviation from its grey by uniform(1 - s, 1 + s)"""
    rgb_noise_std: float = 0.0
    """Gaussian RGB noise of standard deviation uniform(0, this) (0..255 units)"""
    depth_noise_prob: float = 0.0
    """probability that a frame's depth goes through the task's Redwood depth noise"""
    depth_noise_multiplier: float = 1.0
    """its noise multiplier is uniform(0, this) (1: the task's `medium` level)"""
    depth_edge_dropout: float = 0.5
    """its probability of a hole at a depth edge (the task's `medium` level)"""
    depth_holes_prob: float = 0.0
    """probability that a frame's depth gets 1-3 rectangular holes (0 depth)"""
    depth_hole_size: float = 0.25
    """a hole's height and width are uniform(1 pixel, this fraction of the image's)"""


def val_frames_default() -> FrameConfig:
    return FrameConfig(split="val", houses=10, frames_per_house=20, seed=1)


@dataclass
class TrainConfig:
    """Train the RedNet-like RGB-D segmenter on frames of training houses."""

    exp_name: str = "rednet_lite"
    """experiment name (part of the run folder)"""
    seed: int = 0
    """seed of initialisation and batch sampling"""
    frames: FrameConfig = field(default_factory=FrameConfig)
    val_frames: FrameConfig = field(default_factory=val_frames_default)
    camera_frames: tyro.conf.AvoidSubcommands[FrameConfig | None] = None
    """more training frames, from another camera (a robot's 4:3 one: width 160, height 120 has
    the field of view of 640x480), each resized to the network's input as the segmenter resizes
    such a frame at inference (`to_network_frames`) and pooled with `frames`; None: none. A
    config file sets them (configs/segmenter_cameras.yaml); their flags then override it"""
    model: ModelConfig = field(default_factory=ModelConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    threshold: float = 0.5
    """confidence threshold of the validation metrics logged during training"""
    torch_threads: int = 1
    """torch CPU threads (the machine is shared); a resumed run takes the command line's"""
    device: Device = "auto"
    """where the network trains: auto (CUDA when present), cpu or cuda (`xgx.utils.device`)"""
    run_dir: str | None = None
    """run folder (default: runs/segmenter__{exp}__{seed}__{time})"""
    resume: ResumeArg = None
    """continue a run: its folder (from its latest.pt), a checkpoint file, or plain --resume
    with --run-dir"""
    overwrite: bool = False
    """empty an existing --run-dir and start over"""
    init_from: str | None = None
    """start from the weights of this segmenter checkpoint (a training one or an export; its
    network config must equal `model`): a longer schedule or more frames after a finished run.
    The optimiser, the learning-rate schedule and the step count start afresh; the file's
    sha256 and step are recorded in every checkpoint (`init_from_source`)"""
    checkpoint_every: int = 250
    """steps between checkpoints"""
    eval_every: int = 250
    """steps between validation mIoU evaluations (0: never)"""
    max_minutes: float | None = None
    """stop (with a checkpoint) after this much training wall time in this invocation"""
    tensorboard: bool = True
    """write TensorBoard events to the run folder"""
    progress: bool = True
    """progress bar on stderr"""
    cache_frames: bool = True
    """cache rendered frames under data/segmenter/"""


def config_from_dict(d: dict[str, Any]) -> TrainConfig:
    """Inverse of `asdict` for `TrainConfig` (tuples restored, unknown keys refused). Older
    checkpoints kept `flip` and `color_gain` under `optim`: they move to `augment`."""
    d = {**d, "optim": dict(d.get("optim", {}))}
    moved = {k: d["optim"].pop(k) for k in ("flip", "color_gain") if k in d["optim"]}
    if moved:
        d["augment"] = {**d.get("augment", {}), **moved}
    return from_dict(TrainConfig, d, "the checkpoint's config")


def load_config(argv: list[str]) -> TrainConfig:
    """`--config FILE.yaml` gives the defaults (the nesting of `TrainConfig`), other flags
    override them."""
    path, args = split_config_flag(argv)
    default = load_yaml(TrainConfig, path) if path is not None else TrainConfig()
    return tyro.cli(TrainConfig, default=default, args=args)


# ----------------------------------------------------------------------------------------------
# the phases of a step, each a plain function


def to_network_frames(frames: Frames, hw: tuple[int, int], chunk: int = 512) -> Frames:
    """`frames` of another camera at the network's input `hw` (H, W), as `LearnedSegmenter`
    sees such a frame at inference (`xgx.perception.segmenter.to_network_input`): RGB bilinear,
    rounded to the frames' uint8; depth nearest, and the labels nearest, so each pixel keeps
    the label of the pixel its depth is from. The other arrays (poses, houses) are kept."""
    rgb, depth, semantic = [], [], []
    for start in range(0, len(frames), chunk):
        part = slice(start, start + chunk)
        rgb_t, depth_t = to_tensors(frames.rgb[part], frames.depth_m[part])
        rgb_t, depth_t = to_network_input(rgb_t, depth_t, hw)
        labels = torch.from_numpy(frames.semantic[part].astype(np.float32))[:, None]
        labels = F.interpolate(labels, hw, mode="nearest")  # ids -1..5: exact in float
        rgb.append(rgb_t.round().clamp(0, 255).permute(0, 2, 3, 1).numpy().astype(np.uint8))
        depth.append(depth_t[:, 0].numpy().astype(frames.depth_m.dtype))
        semantic.append(labels[:, 0].numpy().astype(frames.semantic.dtype))
    arrays = frames.arrays()
    arrays.update(rgb=np.concatenate(rgb), depth_m=np.concatenate(depth))
    arrays["semantic"] = np.concatenate(semantic)
    return Frames(**arrays)


def pool_frames(*parts: Frames) -> Frames:
    """The frames of `parts` in order, as one set (the same image size)."""
    names = parts[0].arrays()
    return Frames(**{k: np.concatenate([p.arrays()[k] for p in parts]) for k in names})


def training_frames(cfg: TrainConfig) -> Frames:
    """`cfg.frames`, and `cfg.camera_frames` at the network's input (`to_network_frames`)
    after them: rendered, or read from the cache."""
    frames = load_or_render(cfg.frames, cfg.progress, cfg.cache_frames)
    if cfg.camera_frames is None:
        return frames
    other = load_or_render(cfg.camera_frames, cfg.progress, cfg.cache_frames)
    return pool_frames(frames, to_network_frames(other, (cfg.frames.height, cfg.frames.width)))


def class_weights(semantic: np.ndarray, power: float) -> torch.Tensor:
    """float32 (NUM_CLASSES,): (median frequency / frequency) ** power, 1 for absent classes."""
    counts = np.bincount(to_class(semantic).ravel(), minlength=NUM_CLASSES).astype(np.float64)
    freq = counts / max(counts.sum(), 1.0)
    present = freq > 0
    w = np.ones(NUM_CLASSES)
    w[present] = (np.median(freq[present]) / freq[present]) ** power
    return torch.tensor(w, dtype=torch.float32)


def color_jitter(rgb: np.ndarray, rng: np.random.Generator, aug: AugmentConfig) -> np.ndarray:
    """float32 (H, W, 3) in [0, 255]: `rgb` (float, 0..255) with per-channel gain, brightness,
    contrast and saturation drawn from `rng` (each only when on)."""
    out = np.asarray(rgb, np.float32)
    if aug.color_gain > 0:
        out = out * rng.uniform(1 - aug.color_gain, 1 + aug.color_gain, 3).astype(np.float32)
    if aug.brightness > 0:
        out = out * np.float32(rng.uniform(1 - aug.brightness, 1 + aug.brightness))
    if aug.contrast > 0:
        mean = out.mean(dtype=np.float32)
        out = mean + (out - mean) * np.float32(rng.uniform(1 - aug.contrast, 1 + aug.contrast))
    if aug.saturation > 0:
        grey = out @ np.array([0.299, 0.587, 0.114], np.float32)  # ITU-R BT.601 luma
        s = np.float32(rng.uniform(1 - aug.saturation, 1 + aug.saturation))
        out = grey[..., None] + (out - grey[..., None]) * s
    return np.clip(out, 0, 255)


def depth_holes(
    depth_m: np.ndarray, rng: np.random.Generator, max_size: float, count: int
) -> np.ndarray:
    """(H, W) `depth_m` with `count` rectangles of zeros (invalid), each side uniform from one
    pixel to `max_size` of the image's, anywhere in it."""
    out = np.array(depth_m, copy=True)
    h, w = out.shape
    for _ in range(count):
        dh = int(rng.integers(1, max(2, int(max_size * h) + 1)))
        dw = int(rng.integers(1, max(2, int(max_size * w) + 1)))
        i, j = int(rng.integers(h - dh + 1)), int(rng.integers(w - dw + 1))
        out[i : i + dh, j : j + dw] = 0.0
    return out


def augment_frame(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    target: np.ndarray,
    rng: np.random.Generator,
    aug: AugmentConfig,
    depth_range_m: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One frame's augmentation: float32 RGB (H, W, 3) in [0, 255], float32 depth (H, W)
    metres, and the classes (H, W), flipped with the pixels. Draws from `rng` in a fixed order
    (flip, colour, RGB noise, depth noise, holes), each only when on."""
    rgb, depth_m = np.asarray(rgb, np.float32), np.asarray(depth_m, np.float32)
    if aug.flip and rng.random() < 0.5:
        rgb, depth_m, target = rgb[:, ::-1], depth_m[:, ::-1], target[:, ::-1]
    rgb = color_jitter(rgb, rng, aug)
    if aug.rgb_noise_std > 0:
        rgb = rgb_noise(rgb, float(rng.uniform(0, aug.rgb_noise_std)), rng).astype(np.float32)
    if aug.depth_noise_prob > 0 and rng.random() < aug.depth_noise_prob:
        params = DepthNoise(
            noise_multiplier=float(rng.uniform(0, aug.depth_noise_multiplier)),
            edge_dropout=aug.depth_edge_dropout,
        )
        depth_m = depth_noise(depth_m, params, rng, *depth_range_m)
    if aug.depth_holes_prob > 0 and rng.random() < aug.depth_holes_prob:
        depth_m = depth_holes(depth_m, rng, aug.depth_hole_size, int(rng.integers(1, 4)))
    return rgb, depth_m, target


def make_batch(
    frames: Frames,
    index: np.ndarray,
    rng: np.random.Generator,
    aug: AugmentConfig,
    depth_range_m: tuple[float, float] = (0.1, 10.0),
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(B, 3, H, W) RGB in [0, 255], (B, 1, H, W) depth in metres, (B, H, W) int64 classes,
    each frame through `augment_frame` (`depth_range_m`: the camera's valid depth)."""
    parts = [
        augment_frame(
            frames.rgb[i], frames.depth_m[i], to_class(frames.semantic[i]), rng, aug, depth_range_m
        )
        for i in index
    ]
    rgb, depth, target = (np.stack([p[k] for p in parts]) for k in range(3))
    return (
        # contiguous NCHW: with a channels-last-strided batch, backward through this network
        # corrupted the heap (torch 2.13 CPU, reproduced here; a plain conv alone does not)
        torch.from_numpy(np.ascontiguousarray(rgb)).permute(0, 3, 1, 2).contiguous(),
        torch.from_numpy(np.ascontiguousarray(depth))[:, None],
        torch.from_numpy(np.ascontiguousarray(target)),
    )


def learning_rate(step: int, optim: OptimConfig) -> float:
    """Linear warm-up to `lr`, then cosine decay to 5% of it at `steps`."""
    if step < optim.warmup_steps:
        return optim.lr * (step + 1) / optim.warmup_steps
    t = (step - optim.warmup_steps) / max(1, optim.steps - optim.warmup_steps)
    return optim.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(t, 1.0))))


def save_checkpoint(
    run: RunDir,
    model: RedNetLite,
    optimizer: torch.optim.Optimizer,
    cfg: TrainConfig,
    step: int,
    rng: np.random.Generator,
    weights: torch.Tensor,
    train_seconds: float,
    source: dict[str, Any] | None = None,
) -> Path | None:
    """`ckpt/ckpt_{step}.pt` and `latest.pt` (written atomically); `source`: the
    `init_weights` record of a run started from another's weights."""
    state = checkpoint_state(
        "xgx-segmenter",
        __version__,
        asdict(cfg),
        model,
        optimizer,
        step=step,
        frames=step * cfg.optim.batch_size,
        checkpoint_version=CHECKPOINT_VERSION,
        generator_version=GENERATOR_VERSION,
        class_weights=weights,
        train_seconds=train_seconds,
        **({} if source is None else {"init_from_source": source}),
    )
    state["rng"]["generator"] = rng.bit_generator.state  # the batch sampler's own stream
    return run.save(state, step)


def init_weights(model: RedNetLite, path: str, expected: ModelConfig) -> dict[str, Any]:
    """Load the weights of segmenter checkpoint `path` into `model`; returns what to record
    (path, sha256, step, train_seconds). `CheckpointError` (one line) if its network differs."""
    ckpt = load_checkpoint(path)
    found = model_config(ckpt["config"])
    if found != expected:
        raise CheckpointError(
            f"--init-from {path}: its network is {found}, the config's {expected}"
        )
    model.load_state_dict(ckpt["model"])
    return {
        "path": str(path),
        "sha256": file_sha256(path),
        "step": int(ckpt.get("step", -1)),
        "train_seconds": float(ckpt.get("train_seconds", float("nan"))),
    }


def restore_rng(saved: dict[str, Any], rng: np.random.Generator) -> None:
    """The global streams and the batch sampler's (checkpoints before the run-folder helper
    saved torch's and, under "numpy", the sampler's only)."""
    if "generator" in saved:
        rng.bit_generator.state = saved["generator"]
        set_rng_state(saved)
    else:
        torch.set_rng_state(saved["torch"])
        rng.bit_generator.state = saved["numpy"]


# ----------------------------------------------------------------------------------------------
# the loop


def train(
    cfg: TrainConfig,
    frames: Frames,
    val: Frames | None,
    run_dir: Path,
    resume: bool | str | None = False,
) -> dict[str, Any]:
    """Train into `run_dir` (continuing from its latest.pt when `resume` is True, or from the
    checkpoint `resume` names); returns a summary (run_dir, step, train_seconds, parameters,
    history of per-step rows, the model). Raises `Interrupted` after saving on SIGINT/SIGTERM."""
    require_positive(cfg.optim, ("steps", "batch_size", "lr"), prefix="optim.")
    require_positive(cfg, ("checkpoint_every", "torch_threads"))
    torch.set_num_threads(cfg.torch_threads)
    resolve_device(cfg.device)  # a missing GPU is refused before the run folder is touched
    if frames.rgb.shape[1:3] != (cfg.frames.height, cfg.frames.width):
        raise ValueError(
            f"frames are {frames.rgb.shape[1:3]}, config says "
            f"{(cfg.frames.height, cfg.frames.width)}"
        )
    with RunDir.open(run_dir, resume, cfg.overwrite) as run, stop_on_signals() as stop:
        return _train(cfg, frames, val, run, stop)


def _train(
    cfg: TrainConfig, frames: Frames, val: Frames | None, run: RunDir, stop: StopFlag
) -> dict[str, Any]:
    run_dir = run.path
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    device = resolve_device(cfg.device)
    model = RedNetLite(cfg.model).to(device)
    optimizer = torch.optim.AdamW(
        model.parameters(), lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay
    )
    weights = class_weights(frames.semantic, cfg.optim.class_weight_power)
    step, train_seconds = 0, 0.0
    source: dict[str, Any] | None = None
    path = run.resume_checkpoint()
    if path is not None:
        state = run.load_resume({"model", "optimizer", "step", "config"})
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        step, train_seconds = int(state["step"]), float(state["train_seconds"])
        weights = state["class_weights"]
        source = state.get("init_from_source")
        restore_rng(state["rng"], rng)
    else:
        if cfg.init_from is not None:
            source = init_weights(model, cfg.init_from, cfg.model)
        run.write_config(asdict(cfg))
    writer = run.tensorboard(step if path is not None else None) if cfg.tensorboard else None
    hw = (cfg.frames.height, cfg.frames.width)
    depth_range_m = (cfg.frames.camera.min_depth_m, cfg.frames.camera.max_depth_m)
    history: list[dict[str, float]] = []
    saved: Path | None = None
    t_start = time.perf_counter()
    columns = (
        TextColumn("train segmenter"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[sps]:5.2f} steps/s  loss {task.fields[loss]:.3f}"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=Console(stderr=True), disable=not cfg.progress) as bar:
        task = bar.add_task("", total=cfg.optim.steps, completed=step, sps=0.0, loss=0.0)
        first_step = step
        while step < cfg.optim.steps:
            model.train()
            lr = learning_rate(step, cfg.optim)
            for group in optimizer.param_groups:
                group["lr"] = lr
            index = rng.integers(len(frames), size=cfg.optim.batch_size)
            batch = make_batch(frames, index, rng, cfg.augment, depth_range_m)
            rgb, depth, target = (t.to(device) for t in batch)
            logits = model(rgb, depth)
            loss = F.cross_entropy(logits, target, weight=weights.to(device))
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            loss_value = float(loss.detach())
            step += 1
            elapsed = time.perf_counter() - t_start
            sps = (step - first_step) / max(elapsed, 1e-9)
            bar.update(task, completed=step, sps=sps, loss=loss_value)
            row = {"step": step, "loss": loss_value, "lr": lr}
            if writer is not None:
                pixel_acc = float((logits.argmax(1) == target).float().mean())
                tb = {"cross_entropy": loss_value, "lr": lr, "steps_per_s": sps}
                log_row(writer, {**tb, "pixel_accuracy": pixel_acc}, step)
            out_of_time = bool(stop) or (
                cfg.max_minutes is not None and elapsed > 60 * cfg.max_minutes
            )
            last = step == cfg.optim.steps or out_of_time
            if val is not None and cfg.eval_every > 0 and (step % cfg.eval_every == 0 or last):
                seg = LearnedSegmenter(model, hw, cfg.threshold)
                ev = evaluate_frames(seg, val)
                row["val_miou"] = ev["miou"]
                if writer is not None:
                    writer.add_scalar("eval/miou", ev["miou"], step)
                    for name, s in ev["per_class"].items():
                        if not math.isnan(s["iou"]):
                            writer.add_scalar(f"eval/iou_{name}", s["iou"], step)
                bar.console.print(f"step {step}: loss {loss_value:.3f}, val mIoU {ev['miou']:.3f}")
            history.append(row)
            if step % cfg.checkpoint_every == 0 or last:
                saved = save_checkpoint(
                    run,
                    model,
                    optimizer,
                    cfg,
                    step,
                    rng,
                    weights,
                    train_seconds + time.perf_counter() - t_start,
                    source,
                )
            if out_of_time:
                break
    if writer is not None:
        writer.close()
    if stop:
        raise Interrupted(stop.signum, saved, f"step {step}")
    return {
        "run_dir": str(run_dir),
        "step": step,
        "train_seconds": train_seconds + time.perf_counter() - t_start,
        "parameters": num_parameters(model),
        "history": history,
        "model": model.eval(),
    }


def resume_target(cfg: TrainConfig) -> tuple[Path, Path]:
    """(run folder, checkpoint) of `--resume`: a folder (its latest.pt), a checkpoint file (in
    --run-dir, or in the run folder it lies in), or plain --resume with --run-dir."""
    assert cfg.resume is not None
    if cfg.resume == RESUME_LATEST:
        if cfg.run_dir is None:
            raise ValueError("a plain --resume needs --run-dir (or give --resume RUN_DIR)")
        return Path(cfg.run_dir), Path(cfg.run_dir) / "latest.pt"
    target = Path(cfg.resume)
    if target.is_dir():
        return target, target / "latest.pt"
    folder = target.parent.parent if target.parent.name == "ckpt" else target.parent
    return Path(cfg.run_dir) if cfg.run_dir else folder, target


def main(argv: list[str]) -> int:
    cfg = load_config(argv)
    resume: str | None = None
    if cfg.resume is not None:
        run_dir, ckpt = resume_target(cfg)
        cli = cfg
        cfg = config_from_dict(load_checkpoint(ckpt)["config"])
        cfg.max_minutes, cfg.progress, cfg.resume = cli.max_minutes, cli.progress, cli.resume
        cfg.device = cli.device  # where it runs now, not where it ran
        cfg.torch_threads = cli.torch_threads  # the cores it has now (not the model's maths)
        cfg.overwrite = False
        resume = str(ckpt)
    else:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        run_dir = Path(cfg.run_dir or f"runs/segmenter__{cfg.exp_name}__{cfg.seed}__{stamp}")
    torch.set_num_threads(cfg.torch_threads)
    resolve_device(cfg.device)  # before frames are rendered: a missing GPU is one line
    frames = training_frames(cfg)
    val = load_or_render(cfg.val_frames, cfg.progress, cfg.cache_frames) if cfg.eval_every else None
    try:
        result = train(cfg, frames, val, run_dir, resume=resume)
    except (CheckpointError, Interrupted) as exc:
        print(f"xgx segmenter train: {exc}", file=sys.stderr)
        return exc.exit_code if isinstance(exc, Interrupted) else 1
    last = result["history"][-1] if result["history"] else {}
    print(
        json.dumps(
            {
                "run_dir": result["run_dir"],
                "step": result["step"],
                "finished": result["step"] >= cfg.optim.steps,
                "train_seconds": round(result["train_seconds"], 1),
                "parameters": result["parameters"],
                "frames": len(frames),
                "last": last,
            }
        )
    )
    return 0
