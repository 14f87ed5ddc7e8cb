"""Tiny end-to-end runs of `xgx segmenter train` and `xgx segmenter eval` on CPU."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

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
    assert main(["segmenter", "train", "--resume", str(run), "--no-progress"]) == 0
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
