"""Tiny end-to-end runs of `xgx segmenter train` and `xgx segmenter eval` on CPU."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from xgx.cli import main


def test_train_resume_eval(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XGX_DATA_DIR", str(tmp_path / "data"))
    run = tmp_path / "run"
    small = ["--frames.houses", "1", "--frames.frames-per-house", "4", "--frames.width", "32"]
    small += ["--frames.height", "32", "--model.widths", "8", "16", "16", "--model.groups", "4"]
    small += ["--val-frames.houses", "1", "--val-frames.frames-per-house", "2"]
    args = ["segmenter", "train", *small, "--optim.steps", "4", "--checkpoint-every", "2"]
    assert main([*args, "--eval-every", "2", "--run-dir", str(run), "--no-progress"]) == 0
    assert sorted(p.name for p in (run / "ckpt").iterdir()) == ["ckpt_2.pt", "ckpt_4.pt"]
    threads = torch.get_num_threads()
    try:  # a resumed piece runs on the cores it has now, whatever the first one had
        resume = ["segmenter", "train", "--resume", str(run), "--torch-threads", "2"]
        assert main([*resume, "--no-progress"]) == 0
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(threads)
    assert list((tmp_path / "data" / "segmenter").glob("train_*.npz"))  # frames cached
    out = tmp_path / "seg.json"
    png = tmp_path / "examples.png"
    eval_args = ["--checkpoint", str(run / "latest.pt"), "--frames.houses", "1"]
    eval_args += ["--frames.frames-per-house", "3", "--lastmile-episodes", "2"]
    eval_args += ["--lastmile-houses", "1", "--examples", "2", "--examples-png", str(png)]
    assert main(["segmenter", "eval", *eval_args, "--out", str(out), "--no-progress"]) == 0
    result = json.loads(out.read_text())
    assert result["command"].startswith("xgx segmenter eval --checkpoint")
    assert set(result["per_category"]) == {"chair", "bed", "plant", "toilet", "tv_monitor", "sofa"}
    assert result["val_frames"]["num_frames"] == 3 and result["val_frames"]["width"] == 32
    lm = result["lastmile"]
    assert lm["camera"] == "32x32" and lm["episodes"] == 2
    assert sum(lm["paired"].values()) == 2
    assert 0.0 <= lm["learned"]["success"] <= 1.0 and 0.0 <= lm["ground_truth"]["success"] <= 1.0
    assert png.stat().st_size > 1000
    assert Path(lm["records"]).exists()


def test_recipe_config_trains_in_pieces_and_reports_calibration_and_speed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """configs/segmenter_agent_views.yaml at toy size: a piece cut by --max-minutes, the resumed
    rest, then the evaluation on the checkpoint's own validation frames."""
    monkeypatch.setenv("XGX_DATA_DIR", str(tmp_path / "data"))
    recipe = str(Path(__file__).parents[2] / "configs" / "segmenter_agent_views.yaml")
    run = tmp_path / "run"
    tiny = ["--frames.houses", "1", "--frames.frames-per-house", "4", "--frames.width", "32"]
    tiny += ["--frames.height", "32", "--val-frames.houses", "1", "--val-frames.width", "32"]
    tiny += ["--val-frames.frames-per-house", "3", "--val-frames.height", "32"]
    tiny += ["--model.widths", "8", "16", "16", "--model.groups", "4", "--optim.steps", "2"]
    tiny += ["--optim.batch-size", "4", "--checkpoint-every", "1", "--eval-every", "2"]
    train = ["segmenter", "train", "--config", recipe, *tiny, "--run-dir", str(run)]
    assert main([*train, "--max-minutes", "0", "--no-progress"]) == 0  # stops after one step
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (first["step"], first["finished"]) == (1, False)
    assert main(["segmenter", "train", "--resume", str(run), "--no-progress"]) == 0
    second = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (second["step"], second["finished"]) == (2, True)
    out, png = tmp_path / "seg.json", tmp_path / "reliability.png"
    eval_args = ["--checkpoint", str(run / "latest.pt"), "--frames-from-checkpoint"]
    eval_args += ["--lastmile-episodes", "0", "--examples", "0", "--inference-runs", "5"]
    eval_args += ["--reliability-png", str(png), "--out", str(out), "--no-progress"]
    assert main(["segmenter", "eval", *eval_args]) == 0
    result = json.loads(out.read_text())
    assert result["val_frames"]["num_frames"] == 3 and result["val_frames"]["distance_bins"] == 6
    assert result["training"]["model"]["stem"] == "conv"
    assert result["training"]["augment"]["depth_noise_prob"] == 0.5
    assert sum(v["frames"] for v in result["by_view"]["view"].values()) == 3
    assert [r["lo_m"] for r in result["by_view"]["goal_distance"]] == [
        0.3,
        1.25,
        2.2,
        3.15,
        4.1,
        5.05,
    ]
    top = result["calibration"]["top_label"]
    assert len(top["bins"]) == 15 and 0.0 <= top["ece"] <= 1.0 and top["pixels"] == 3 * 32 * 32
    inference = result["inference"]
    assert inference["runs"] == 5 and inference["torch_threads"] == 1
    assert inference["cpu_median_ms"] > 0 and inference["median_ms"] > 0
    assert inference["budget_ms"] == 5.0 and isinstance(inference["within_budget"], bool)
    assert png.stat().st_size > 1000
    # the same checkpoint on frames of a 4:3 camera, resized to its input as at inference
    cam_out = tmp_path / "seg_40x30.json"
    cam_args = [a for a in eval_args if a not in (str(png), "--reliability-png")]
    cam_args[cam_args.index(str(out))] = str(cam_out)
    assert main(["segmenter", "eval", *cam_args, "--camera", "40x30"]) == 0
    wide = json.loads(cam_out.read_text())
    assert wide["camera"] == "40x30" and result["camera"] == "32x32"
    assert (wide["val_frames"]["width"], wide["val_frames"]["height"]) == (40, 30)
    assert wide["calibration"]["top_label"]["pixels"] == 3 * 40 * 30


def test_cameras_config_starts_from_the_shipped_segmenter_with_4x3_frames(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """configs/segmenter_cameras.yaml at toy size: the shipped weights, square frames and a 4:3
    camera's pooled, one step."""
    monkeypatch.setenv("XGX_DATA_DIR", str(tmp_path / "data"))
    config = str(Path(__file__).parents[2] / "configs" / "segmenter_cameras.yaml")
    tiny = ["--frames.houses", "1", "--frames.frames-per-house", "2", "--frames.width", "32"]
    tiny += ["--frames.height", "32", "--camera-frames.houses", "1"]
    tiny += ["--camera-frames.frames-per-house", "2", "--camera-frames.width", "40"]
    tiny += ["--camera-frames.height", "30", "--optim.steps", "1", "--optim.batch-size", "2"]
    tiny += ["--eval-every", "0", "--checkpoint-every", "1"]
    run = tmp_path / "run"
    train = ["segmenter", "train", "--config", config, *tiny, "--run-dir", str(run)]
    assert main([*train, "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (summary["step"], summary["frames"]) == (1, 4)
    saved = torch.load(run / "latest.pt", weights_only=False)
    assert saved["config"]["camera_frames"]["width"] == 40
    assert saved["init_from_source"]["path"].endswith("segmenter_rednet_lite_128.pt")
