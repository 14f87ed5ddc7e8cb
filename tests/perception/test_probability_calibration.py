"""The segmenter's probability calibration (`xgx.perception.calibration`) and
`xgx segmenter calibrate`: hand-computed logits, a fit that recovers a known temperature and
biases, the checkpoint round trip (the operating point dropped, the weights untouched), and a
tiny end-to-end run of the command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from perception_testkit import tiny_config, tiny_frames

from xgx.cli import main
from xgx.perception.calibration import IDENTITY, Calibration, fit, nll, write_calibration
from xgx.perception.labels import NUM_CLASSES, to_class
from xgx.perception.segmenter import (
    LearnedSegmenter,
    export_model,
    read_operating_point,
    to_tensors,
    write_operating_point,
)
from xgx.train.segmenter import train
from xgx.train.segmenter_calibration import pixel_logits
from xgx.utils.checkpoint import CheckpointError

POINT = {
    "threshold": 0.8,
    "min_component_pixels": 0,
    "goal_evidence": True,
    "confirm_frames": 2,
    "confirm_probability": 0.9,
    "verify_steps": 0,
    "goal_erode_px": 1,
    "chosen_on": {"dataset": "data/x.json.gz", "episodes": 4},
    "criterion": "success, then SPL",
    "command": "python benchmarks/segmenter_operating_point.py",
    "success": 0.75,
    "spl": 0.5,
}


def test_apply_by_hand_and_the_identity() -> None:
    cal = Calibration(2.0, (0.0, -1.0, 0.5, 0.0, 0.0, 0.0, 3.0))
    logits = torch.arange(NUM_CLASSES, dtype=torch.float32).view(1, NUM_CLASSES, 1, 1)
    out = cal.apply(logits).view(-1).tolist()
    # logit / 2 + bias: 0, 0.5 - 1, 1 + 0.5, 1.5, 2, 2.5, 3 + 3
    assert out == pytest.approx([0.0, -0.5, 1.5, 1.5, 2.0, 2.5, 6.0])
    flat = torch.randn(5, NUM_CLASSES)
    assert torch.equal(IDENTITY.apply(flat), flat)
    assert cal.apply(flat)[:, 6].tolist() == pytest.approx((flat[:, 6] / 2 + 3).tolist())


@pytest.mark.parametrize(
    ("temperature", "bias", "match"),
    [
        (0.0, (0.0,) * NUM_CLASSES, "temperature"),
        (math.nan, (0.0,) * NUM_CLASSES, "temperature"),
        (1.0, (0.0,) * (NUM_CLASSES - 1), "class_bias"),
        (1.0, (0.5,) + (0.0,) * (NUM_CLASSES - 1), "other"),
    ],
)
def test_malformed_calibrations_are_refused(
    temperature: float, bias: tuple[float, ...], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        Calibration(temperature, bias)


def test_fit_recovers_a_known_temperature_and_biases() -> None:
    g = torch.Generator().manual_seed(0)
    raw = 3.0 * torch.randn(100_000, NUM_CLASSES, generator=g)
    true = Calibration(1.6, (0.0, -2.0, -1.5, -0.5, 0.3, -1.0, 1.0))
    labels = torch.multinomial(torch.softmax(true.apply(raw), 1), 1, generator=g)[:, 0]
    fitted = fit(raw, labels)
    assert fitted.temperature == pytest.approx(1.6, rel=0.03)
    assert np.allclose(fitted.class_bias, true.class_bias, atol=0.06)
    assert nll(raw, labels, fitted) < nll(raw, labels, IDENTITY)


@pytest.fixture(scope="module")
def seg(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("calibration_run")
    train(tiny_config(3), tiny_frames(), None, run)
    return export_model(run / "latest.pt", run / "seg.pt")


def test_pixel_draw_reads_the_network_logits_at_those_pixels(seg: Path) -> None:
    live = LearnedSegmenter.from_checkpoint(seg)
    frames = tiny_frames()
    n, h, w = frames.semantic.shape
    logits, labels = pixel_logits(live, frames, n * h * w, seed=0, batch=3)  # every pixel
    with torch.no_grad():
        rgb, depth = to_tensors(frames.rgb, frames.depth_m)
        full = live.model(rgb, depth).permute(0, 2, 3, 1).reshape(-1, NUM_CLASSES)
    assert torch.allclose(logits, full, atol=1e-5)
    assert torch.equal(labels, torch.as_tensor(to_class(frames.semantic).reshape(-1)).long())
    some, _ = pixel_logits(live, frames, 100, seed=1, batch=3)
    assert some.shape == (100, NUM_CLASSES)
    assert all(any(torch.allclose(r, f, atol=1e-5) for f in full) for r in some[:5])


def test_recording_a_calibration_drops_the_point_and_shapes_the_probabilities(
    seg: Path, tmp_path: Path
) -> None:
    path = tmp_path / "seg.pt"
    path.write_bytes(seg.read_bytes())
    write_operating_point(path, POINT)
    raw = LearnedSegmenter.from_checkpoint(path)
    assert raw.calibration is None and raw.threshold == 0.8
    cal = Calibration(1.5, (0.0, 1.0, -1.0, 0.5, 0.0, 0.0, -0.5))
    assert write_calibration(path, cal, {"command": "test"}) is True
    assert read_operating_point(path) is None  # chosen for other probabilities
    loaded = LearnedSegmenter.from_checkpoint(path)
    assert loaded.calibration == cal and loaded.threshold == 0.5
    a, b = raw.model.state_dict(), loaded.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)  # the weights untouched
    frames = tiny_frames()
    with torch.no_grad():
        rgb, depth = to_tensors(frames.rgb, frames.depth_m)
        expected = torch.softmax(cal.apply(raw.model(rgb, depth)), 1)
    got = loaded.probabilities(frames.rgb, frames.depth_m)
    assert torch.allclose(got, expected, atol=1e-6)
    assert not torch.allclose(got, raw.probabilities(frames.rgb, frames.depth_m), atol=1e-3)
    # a re-export keeps it; recording a point afterwards keeps it too
    again = export_model(path, tmp_path / "again.pt")
    write_operating_point(again, POINT)
    kept = LearnedSegmenter.from_checkpoint(again)
    assert kept.calibration == cal and kept.threshold == 0.8
    assert write_calibration(path, cal, {}) is False  # no point left to drop


def test_a_malformed_recorded_calibration_is_one_line(seg: Path, tmp_path: Path) -> None:
    state = torch.load(seg, weights_only=False)
    state["calibration"] = {"temperature": -1.0, "class_bias": [0.0] * NUM_CLASSES}
    torch.save(state, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="calibration: .*temperature"):
        LearnedSegmenter.from_checkpoint(tmp_path / "bad.pt")


def test_calibrate_command_fits_on_held_out_houses_and_refuses_training_ones(
    seg: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XGX_DATA_DIR", str(tmp_path / "data"))
    path = tmp_path / "seg.pt"
    path.write_bytes(seg.read_bytes())
    write_operating_point(path, POINT)
    base = ["segmenter", "calibrate", "--checkpoint", str(path), "--frames.houses", "1"]
    base += ["--frames.frames-per-house", "3", "--pixels", "2000", "--no-progress"]
    # the checkpoint trained on training house 0
    assert main([*base, "--frames.first-house", "0"]) == 1
    out = tmp_path / "calibration.json"
    assert main([*base, "--frames.first-house", "1000", "--write", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["command"].startswith("xgx segmenter calibrate --checkpoint")
    assert result["frames"]["first_house"] == 1000 and result["frames"]["num_frames"] == 3
    assert result["frames"]["width"] == 32  # the checkpoint's resolution
    assert result["pixels"] == 2000 and result["dropped_operating_point"] is True
    assert result["nll"]["after"] <= result["nll"]["before"] + 1e-6
    assert set(result["after"]["iou"]) == set(result["before"]["iou"])
    assert result["checkpoint_sha256"] != result["checkpoint_sha256_before"]
    loaded = LearnedSegmenter.from_checkpoint(path)
    assert loaded.calibration is not None
    assert loaded.calibration.temperature == pytest.approx(result["temperature"])
    assert read_operating_point(path) is None
