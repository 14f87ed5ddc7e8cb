"""The segmenter's training loop: overfitting a handful of frames, checkpoints, resume."""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest
import torch
from perception_testkit import EVERY_AUGMENTATION, TINY_FRAMES, tiny_config, tiny_frames

from xgx.envs.objectnav.frames import render_frames
from xgx.perception.labels import to_class
from xgx.perception.model import ModelConfig, RedNetLite
from xgx.perception.segmenter import LearnedSegmenter
from xgx.train.segmenter import (
    AugmentConfig,
    class_weights,
    config_from_dict,
    learning_rate,
    make_batch,
    to_network_frames,
    train,
    training_frames,
)


def test_network_shapes_and_stride_check() -> None:
    net = RedNetLite(ModelConfig(widths=(8, 16, 16, 32), groups=4))
    out = net(torch.zeros(2, 3, 48, 64), torch.zeros(2, 1, 48, 64))
    assert out.shape == (2, 7, 48, 64)
    with pytest.raises(ValueError, match="multiple of 16"):
        net(torch.zeros(1, 3, 40, 64), torch.zeros(1, 1, 40, 64))


def test_batch_flip_moves_labels_with_pixels() -> None:
    rng = np.random.default_rng(0)
    flips = AugmentConfig(flip=True, color_gain=0.0)
    for _ in range(8):  # at least one flipped and one unflipped frame, almost surely
        rgb, depth, target = make_batch(tiny_frames(), np.array([0]), rng, flips)
        plain = to_class(tiny_frames().semantic[0])
        flipped = np.array_equal(target[0].numpy(), plain[:, ::-1])
        assert flipped or np.array_equal(target[0].numpy(), plain)
        ref = tiny_frames().rgb[0][:, ::-1] if flipped else tiny_frames().rgb[0]
        assert np.array_equal(rgb[0].permute(1, 2, 0).numpy(), ref.astype(np.float32))
        depth_ref = tiny_frames().depth_m[0][:, ::-1] if flipped else tiny_frames().depth_m[0]
        assert np.array_equal(depth[0, 0].numpy(), depth_ref.astype(np.float32))
        assert rgb.is_contiguous() and depth.shape == (1, 1, 32, 32)


def test_class_weights_favour_rare_classes() -> None:
    w = class_weights(tiny_frames().semantic, 0.5)
    present = np.unique(to_class(tiny_frames().semantic))
    assert 0 in present and len(present) > 1
    assert all(w[0] < w[c] for c in present if c != 0)  # "other" dominates: lowest weight


def test_learning_rate_warms_up_then_decays() -> None:
    optim = tiny_config(100).optim
    assert learning_rate(0, optim) < learning_rate(9, optim) == pytest.approx(optim.lr)
    assert learning_rate(99, optim) == pytest.approx(0.05 * optim.lr, rel=0.01)


def test_tiny_run_overfits_and_checkpoint_gives_identical_masks(tmp_path: Path) -> None:
    cfg = tiny_config(200, AugmentConfig(color_gain=0.0, flip=False))
    result = train(cfg, tiny_frames(), None, tmp_path)
    losses = [row["loss"] for row in result["history"]]
    assert losses[-1] < 0.25 * losses[0]
    live = LearnedSegmenter(result["model"], (32, 32), threshold=0.0)
    pred = live.predict_batch(tiny_frames().rgb, tiny_frames().depth_m.astype(np.float32))
    assert (pred == tiny_frames().semantic).mean() > 0.95
    objects = tiny_frames().semantic >= 0
    assert objects.any() and (pred[objects] == tiny_frames().semantic[objects]).mean() > 0.8
    loaded = LearnedSegmenter.from_checkpoint(tmp_path / "latest.pt", threshold=0.0)
    assert loaded.input_hw == (32, 32)
    again = loaded.predict_batch(tiny_frames().rgb, tiny_frames().depth_m.astype(np.float32))
    assert np.array_equal(pred, again)
    assert (tmp_path / "ckpt" / "ckpt_200.pt").exists() and (tmp_path / "config.yaml").exists()


def test_resume_continues_exactly(tmp_path: Path) -> None:
    # warm-up (10 steps) covers all 6 steps, so the schedule does not depend on the total
    straight = train(tiny_config(6), tiny_frames(), None, tmp_path / "a")
    train(tiny_config(3), tiny_frames(), None, tmp_path / "b")
    resumed = train(tiny_config(6), tiny_frames(), None, tmp_path / "b", resume=True)
    assert resumed["step"] == 6 and len(resumed["history"]) == 3
    a, b = straight["model"].state_dict(), resumed["model"].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_confidence_threshold_turns_unsure_pixels_into_other() -> None:
    net = RedNetLite(ModelConfig(widths=(8, 16, 16), groups=4))
    with torch.no_grad():  # an untrained net is unsure everywhere: top probability ~1/7
        sure = LearnedSegmenter(net, (32, 32), threshold=0.0).predict(
            tiny_frames().rgb[0], tiny_frames().depth_m[0].astype(np.float32)
        )
        unsure = LearnedSegmenter(net, (32, 32), threshold=0.99).predict(
            tiny_frames().rgb[0], tiny_frames().depth_m[0].astype(np.float32)
        )
    assert sure.shape == (32, 32) and sure.dtype == np.int32
    assert (unsure == -1).all() and sure.min() >= -1 and sure.max() <= 5


def test_exported_model_predicts_like_the_checkpoint(tmp_path: Path) -> None:
    from xgx.perception.segmenter import export_model

    train(tiny_config(3), tiny_frames(), None, tmp_path)
    slim = export_model(tmp_path / "latest.pt", tmp_path / "slim.pt")
    assert slim.stat().st_size < (tmp_path / "latest.pt").stat().st_size
    a = LearnedSegmenter.from_checkpoint(tmp_path / "latest.pt", 0.0)
    b = LearnedSegmenter.from_checkpoint(slim, 0.0)
    rgb, depth = tiny_frames().rgb, tiny_frames().depth_m.astype(np.float32)
    assert np.array_equal(a.predict_batch(rgb, depth), b.predict_batch(rgb, depth))


def test_single_frame_depth_layouts_agree_with_the_batch() -> None:
    net = RedNetLite(ModelConfig(widths=(8, 16, 16), groups=4))
    seg = LearnedSegmenter(net, (32, 32), threshold=0.0)
    rgb, depth = tiny_frames().rgb, tiny_frames().depth_m.astype(np.float32)
    batch = seg.predict_batch(rgb, depth)
    assert np.array_equal(seg.predict(rgb[1], depth[1]), batch[1])  # (H, W)
    assert np.array_equal(seg.predict(rgb[1], depth[1][..., None]), batch[1])  # (H, W, 1): env
    with pytest.raises(ValueError, match="do not match"):
        seg.predict(rgb[1], depth[1][:16])
    with pytest.raises(ValueError, match="does not match"):
        net(torch.zeros(1, 3, 32, 32), torch.zeros(2, 1, 32, 32))


def test_an_existing_run_is_refused_and_the_checkpoint_holds_every_random_stream(
    tmp_path: Path,
) -> None:
    from xgx.utils.runs import RunDirError

    train(tiny_config(2), tiny_frames(), None, tmp_path)
    with pytest.raises(RunDirError, match="--resume to continue it or --overwrite"):
        train(tiny_config(2), tiny_frames(), None, tmp_path)
    state = torch.load(tmp_path / "latest.pt", weights_only=False)
    assert {"python", "numpy", "torch", "generator"} <= set(state["rng"])
    assert (state["step"], state["kind"]) == (2, "xgx-segmenter")
    cfg = tiny_config(2)
    cfg.overwrite = True
    assert train(cfg, tiny_frames(), None, tmp_path)["step"] == 2


def test_two_step_smoke_run_with_every_augmentation_resumes_exactly(tmp_path: Path) -> None:
    aug = EVERY_AUGMENTATION
    straight = train(tiny_config(2, aug), tiny_frames(), None, tmp_path / "a")
    train(tiny_config(1, aug), tiny_frames(), None, tmp_path / "b")
    resumed = train(tiny_config(2, aug), tiny_frames(), None, tmp_path / "b", resume=True)
    assert resumed["step"] == 2 and [r["step"] for r in resumed["history"]] == [2]
    a, b = straight["model"].state_dict(), resumed["model"].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert straight["history"][-1]["loss"] == resumed["history"][-1]["loss"]


def test_older_checkpoint_configs_move_flip_and_colour_gain_to_augment() -> None:
    from dataclasses import asdict

    from xgx.train.segmenter import config_from_dict

    old = asdict(tiny_config(2))
    del old["augment"]
    old["optim"].update(flip=False, color_gain=0.3)
    cfg = config_from_dict(old)
    assert (cfg.augment.flip, cfg.augment.color_gain) == (False, 0.3)
    assert cfg.augment.depth_noise_prob == 0.0 and cfg.optim.steps == 2


def test_conv_stages_are_lighter_and_old_configs_keep_residual_blocks() -> None:
    from xgx.perception.model import num_parameters
    from xgx.perception.segmenter import model_config

    block = RedNetLite(ModelConfig(widths=(8, 16, 32, 96)))
    stem = RedNetLite(ModelConfig(widths=(8, 16, 32, 96), stem="conv"))
    both = RedNetLite(ModelConfig(widths=(8, 16, 32, 96), stem="conv", depth_stages="conv"))
    assert num_parameters(both) < num_parameters(stem) < num_parameters(block)
    assert num_parameters(both.rgb_stages) == num_parameters(block.rgb_stages)  # RGB untouched
    out = both(torch.zeros(1, 3, 32, 32), torch.zeros(1, 1, 32, 32))
    assert out.shape == (1, 7, 32, 32)
    old = model_config({"model": {"widths": [16, 32], "groups": 8}})
    assert (old.stem, old.depth_stages) == ("block", "block")


def test_init_from_starts_from_the_weights_with_a_fresh_schedule(tmp_path: Path) -> None:
    from dataclasses import replace

    from xgx.train.segmenter import init_weights
    from xgx.utils.checkpoint import CheckpointError
    from xgx.utils.hashing import file_sha256

    first = train(tiny_config(3), tiny_frames(), None, tmp_path / "a")
    source = tmp_path / "a" / "latest.pt"
    cfg = replace(tiny_config(2), init_from=str(source))
    second = train(cfg, tiny_frames(), None, tmp_path / "b", resume=False)
    assert second["step"] == 2  # the step count starts afresh
    assert second["history"][0]["lr"] == pytest.approx(learning_rate(0, cfg.optim))
    ckpt = torch.load(tmp_path / "b" / "latest.pt", weights_only=False)
    assert ckpt["init_from_source"]["sha256"] == file_sha256(source)
    assert ckpt["init_from_source"]["step"] == 3
    fresh = RedNetLite(cfg.model)
    record = init_weights(fresh, str(source), cfg.model)
    a, b = first["model"].state_dict(), fresh.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a) and record["step"] == 3
    other = replace(tiny_config(1), init_from=str(source))
    other.model = replace(other.model, widths=(8, 16, 32))
    with pytest.raises(CheckpointError, match="--init-from .* its network is"):
        train(other, tiny_frames(), None, tmp_path / "d")


class _InputRecorder(torch.nn.Module):
    """A stand-in network that records what it is given and returns zero logits."""

    def __init__(self) -> None:
        super().__init__()
        self.unused = torch.nn.Parameter(torch.zeros(1))  # the segmenter reads its device
        self.seen: list[tuple[torch.Tensor, torch.Tensor]] = []

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        self.seen.append((rgb.clone(), depth.clone()))
        return torch.zeros(rgb.shape[0], 7, *rgb.shape[-2:])


def test_another_cameras_training_frames_are_what_inference_gives_the_network() -> None:
    # 40x30 frames (a 4:3 camera) into a 32x32 network: the training frames must be the
    # network's input at inference, up to the uint8 rounding of RGB
    wide = render_frames(replace(TINY_FRAMES, width=40, height=30), progress=False)
    recorder = _InputRecorder()
    seg = LearnedSegmenter(recorder, (32, 32))  # type: ignore[arg-type]
    seg.predict_batch(wide.rgb, wide.depth_m.astype(np.float32))
    rgb_in, depth_in = recorder.seen[0]
    resized = to_network_frames(wide, (32, 32), chunk=3)  # chunks: 3 + 1 frames
    assert resized.rgb.shape == (4, 32, 32, 3) and resized.rgb.dtype == np.uint8
    assert resized.depth_m.dtype == wide.depth_m.dtype and resized.semantic.dtype == np.int8
    got = torch.from_numpy(resized.rgb.astype(np.float32)).permute(0, 3, 1, 2)
    assert float((got - rgb_in).abs().max()) <= 0.5
    assert np.array_equal(resized.depth_m.astype(np.float32), depth_in[:, 0].numpy())
    # the labels come from the pixel the depth came from: the nearest source pixel
    rows = np.floor(np.arange(32) * 30 / 32).astype(int)
    cols = np.floor(np.arange(32) * 40 / 32).astype(int)
    assert np.array_equal(resized.semantic, wide.semantic[:, rows[:, None], cols[None, :]])
    assert (resized.semantic >= 0).any()
    assert np.array_equal(resized.pose, wide.pose) and np.array_equal(resized.house, wide.house)


def test_camera_frames_are_pooled_after_the_square_ones_and_train() -> None:
    cfg = replace(
        tiny_config(4),
        camera_frames=replace(TINY_FRAMES, width=40, height=30, seed=5),
        cache_frames=False,
    )
    frames = training_frames(cfg)
    assert frames.rgb.shape == (8, 32, 32, 3)
    assert np.array_equal(frames.rgb[:4], tiny_frames().rgb)
    other = render_frames(cfg.camera_frames, progress=False)  # type: ignore[arg-type]
    assert np.array_equal(frames.semantic[4:], to_network_frames(other, (32, 32)).semantic)
    assert len(training_frames(replace(cfg, camera_frames=None))) == 4
    # a config file names them like any other frames
    assert config_from_dict(asdict(cfg)).camera_frames == cfg.camera_frames
