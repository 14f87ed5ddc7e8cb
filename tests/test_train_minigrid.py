"""End-to-end trainer checks: CLI run, determinism, checkpoint round trip, resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from xgx.cli import main as cli_main
from xgx.train.minigrid import RunConfig, build_policy, load_checkpoint, train_run
from xgx.train.minigrid import main as minigrid_main

TINY = dict(num_envs=4, num_steps=64, eval_episodes=0, tensorboard=False)


def _curve_without_timing(curve: list[dict[str, float]]) -> list[dict[str, float | None]]:
    """The curve minus wall-clock fields, NaN (a stat with no steps to average) as None so that
    equal curves compare equal."""
    return [
        {k: (None if v != v else v) for k, v in row.items() if k != "steps_per_s"} for row in curve
    ]


def test_cli_run_2000_frames_writes_plot_summary_and_checkpoints(tmp_path: Path) -> None:
    code = cli_main(
        [
            "minigrid",
            "--env", "MiniGrid-Empty-5x5-v0",
            "--seeds", "0",
            "--frames", "2048",
            "--out-dir", str(tmp_path),
            "--run.num-envs", "4",
            "--run.num-steps", "128",
            "--run.eval-episodes", "4",
        ]
    )  # fmt: skip
    assert code == 0
    summary = json.loads((tmp_path / "summary_MiniGrid-Empty-5x5-v0.json").read_text())
    assert set(summary["algos"]) == {"ppo", "xgx"}
    for algo in ("ppo", "xgx"):
        entry = summary["algos"][algo]
        assert entry["frames"] == [2048]
        assert 0.0 <= entry["eval_policy+exploit"]["mean"] <= 1.0
        run = tmp_path / f"MiniGrid-Empty-5x5-v0__{algo}__0"
        assert (run / "latest.pt").exists() and (run / "curve.csv").exists()
        assert (run / "config.yaml").exists()
        assert any(run.glob("events.out.tfevents.*"))
    assert (tmp_path / "return_MiniGrid-Empty-5x5-v0.png").stat().st_size > 10_000
    # the XGX run really used the planner
    assert summary["algos"]["xgx"]["teacher_fraction"]["mean"] > 0.0
    assert summary["algos"]["ppo"]["teacher_fraction"]["mean"] == 0.0


def test_existing_run_dir_needs_resume_or_overwrite(tmp_path: Path) -> None:
    (tmp_path / "empty__ppo__0").mkdir()
    (tmp_path / "empty__ppo__0" / "config.yaml").write_text("{}\n")
    with pytest.raises(ValueError, match="--resume"):
        minigrid_main(["--algo", "ppo", "--seeds", "0", "--out-dir", str(tmp_path)])


def test_same_seed_gives_same_curve(tmp_path: Path) -> None:
    cfg = RunConfig(env="MiniGrid-Empty-5x5-v0", algo="xgx", seed=3, frames=768, **TINY)  # type: ignore[arg-type]
    a = train_run(cfg, tmp_path / "a")
    b = train_run(cfg, tmp_path / "b")
    assert _curve_without_timing(a["curve"]) == _curve_without_timing(b["curve"])
    c = train_run(RunConfig(**{**cfg.__dict__, "seed": 4}), tmp_path / "c")
    assert _curve_without_timing(a["curve"]) != _curve_without_timing(c["curve"])


def test_checkpoint_round_trip_gives_identical_actions(tmp_path: Path) -> None:
    cfg = RunConfig(env="MiniGrid-Empty-5x5-v0", algo="ppo", frames=256, **TINY)  # type: ignore[arg-type]
    train_run(cfg, tmp_path)
    state = load_checkpoint(tmp_path / "latest.pt")
    policy = build_policy(cfg, 3)
    policy.load_state_dict(state["model"])
    trained = build_policy(cfg, 3)
    trained.load_state_dict(
        torch.load(tmp_path / "ckpt" / "ckpt_256.pt", weights_only=False)["model"]
    )
    obs = {"image": torch.randint(0, 6, (8, 7, 7, 3), dtype=torch.uint8)}
    h = policy.initial_hidden(8)
    start = torch.ones(8, dtype=torch.bool)
    prev = torch.zeros(8, dtype=torch.long)
    a1, d1, v1, _ = policy.act(obs, h, start, prev, deterministic=True)
    a2, d2, v2, _ = trained.act(obs, h, start, prev, deterministic=True)
    assert torch.equal(a1, a2)
    torch.testing.assert_close(d1.logits, d2.logits)
    torch.testing.assert_close(v1, v2)


def test_resume_continues_step_count_and_curve(tmp_path: Path) -> None:
    first = RunConfig(
        env="MiniGrid-Empty-5x5-v0", algo="xgx", frames=512, checkpoint_every=1, **TINY
    )  # type: ignore[arg-type]
    short = train_run(first, tmp_path)
    assert short["frames"] == 512
    longer = RunConfig(**{**first.__dict__, "frames": 1024})
    resumed = train_run(longer, tmp_path, resume=True)
    assert resumed["frames"] == 1024
    assert [r["frames"] for r in resumed["curve"]] == [256, 512, 768, 1024]
    assert _curve_without_timing(resumed["curve"][:2]) == _curve_without_timing(short["curve"])
    assert load_checkpoint(tmp_path / "latest.pt")["frames"] == 1024


def test_corrupt_checkpoint_gives_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "latest.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(RuntimeError, match=r"checkpoint .*latest.pt is unreadable"):
        load_checkpoint(bad)
    torch.save({"model": {}}, bad)
    with pytest.raises(RuntimeError, match="lacks"):
        load_checkpoint(bad)
