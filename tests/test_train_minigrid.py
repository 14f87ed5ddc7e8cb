"""End-to-end trainer checks: CLI run, determinism, checkpoint round trip, resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from xgx.cli import main as cli_main
from xgx.train.minigrid import RunConfig, build_policy, load_checkpoint, train_run
from xgx.train.minigrid import main as minigrid_main
from xgx.utils.checkpoint import CheckpointError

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
    # the return at this command's budget, named by it (it was always "_at_500000")
    assert summary["at_frames"] == 2048 and "train_return_at_2048" in summary["algos"]["ppo"]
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


EMPTY5 = "MiniGrid-Empty-5x5-v0"
ROOT = Path(__file__).resolve().parents[1]


def test_an_existing_run_is_refused_and_overwrite_starts_over(tmp_path: Path) -> None:
    cfg = RunConfig(env=EMPTY5, algo="ppo", frames=256, **TINY)  # type: ignore[arg-type]
    train_run(cfg, tmp_path)
    with pytest.raises(ValueError, match="--resume to continue it or --overwrite"):
        train_run(cfg, tmp_path)
    again = train_run(replace(cfg, frames=512), tmp_path, overwrite=True)
    assert [r["frames"] for r in again["curve"]] == [256, 512]  # from the start, not resumed


def test_resume_with_another_env_count_reaches_the_budget_exactly(tmp_path: Path) -> None:
    cfg = RunConfig(env=EMPTY5, algo="xgx", frames=512, **TINY)  # type: ignore[arg-type]
    train_run(cfg, tmp_path)  # 4 envs x 64 steps: 2 updates
    more = replace(cfg, num_envs=8, frames=1000)  # 488 frames left: 61 steps of 8 envs
    resumed = train_run(more, tmp_path, resume=True)
    assert resumed["frames"] == 1000
    assert [r["frames"] for r in resumed["curve"]] == [256, 512, 1000]
    assert load_checkpoint(tmp_path / "latest.pt")["frames"] == 1000
    assert (tmp_path / "ckpt" / "ckpt_1000.pt").exists()
    # the budget already reached: nothing more is trained
    assert train_run(more, tmp_path, resume=True)["frames"] == 1000


def test_a_changed_hidden_size_is_refused_by_name_before_anything_is_written(
    tmp_path: Path,
) -> None:
    cfg = RunConfig(env=EMPTY5, algo="ppo", frames=256, **TINY)  # type: ignore[arg-type]
    train_run(cfg, tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    with pytest.raises(CheckpointError, match=r"changed hidden_size \(checkpoint 64, now 32\)"):
        train_run(replace(cfg, hidden_size=32, frames=512), tmp_path, resume=True)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert after == before  # config.yaml (and everything else) as it was


def test_a_resumed_run_continues_the_saved_random_stream(tmp_path: Path) -> None:
    """Two resumes from one checkpoint are identical, and one whose saved torch stream is
    replaced is not: the stream comes from the checkpoint, not from the seed."""
    import shutil

    cfg = RunConfig(env=EMPTY5, algo="ppo", frames=256, **TINY)  # type: ignore[arg-type]
    train_run(cfg, tmp_path / "base")
    state = torch.load(tmp_path / "base" / "latest.pt", weights_only=False)
    assert {"python", "numpy", "torch"} <= set(state["rng"])
    curves = []
    for name in ("a", "b", "other"):
        shutil.copytree(tmp_path / "base", tmp_path / name)
        if name == "other":
            state["rng"]["torch"] = torch.Generator().manual_seed(123).get_state()
            torch.save(state, tmp_path / name / "latest.pt")
        curves.append(train_run(replace(cfg, frames=512), tmp_path / name, resume=True)["curve"])
    a, b, other = (_curve_without_timing(c) for c in curves)
    assert a == b and a[-1] != other[-1]


def _xgx(args: list[str]) -> subprocess.Popen[str]:
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "xgx.cli", *args]
    return subprocess.Popen(
        cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_for(path_glob: tuple[Path, str], proc: subprocess.Popen[str], timeout_s: float) -> None:
    folder, pattern = path_glob
    deadline = time.time() + timeout_s
    while time.time() < deadline and proc.poll() is None:
        if list(folder.glob(pattern)):
            return
        time.sleep(0.05)
    raise AssertionError(f"no {pattern} in {folder} (exit {proc.poll()})")


MINIGRID_RUN = ["--run.num-envs", "4", "--run.num-steps", "16", "--run.eval-episodes", "0"]
MINIGRID_RUN += ["--run.checkpoint-every", "1", "--run.no-tensorboard"]
MINIGRID_RUN += ["--run.ppo.epochs", "1", "--run.ppo.num-minibatches", "1"]


def test_sigterm_saves_a_checkpoint_and_stops_in_one_line(tmp_path: Path) -> None:
    args = ["minigrid", "--env", EMPTY5, "--algo", "ppo", "--seeds", "0", "--frames", "10000000"]
    proc = _xgx([*args, "--out-dir", str(tmp_path), *MINIGRID_RUN])
    run = tmp_path / f"{EMPTY5}__ppo__0"
    _wait_for((run / "ckpt", "ckpt_*.pt"), proc, 120)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    lines = err.strip().splitlines()
    assert lines[-1].startswith("xgx minigrid: stopped by SIGTERM at ") and "Traceback" not in err
    state = torch.load(run / "latest.pt", weights_only=False)
    assert f"checkpoint {run / 'ckpt' / 'ckpt_'}{state['frames']}.pt" in lines[-1]
    assert state["frames"] == state["curve"][-1]["frames"] == 64 * len(state["curve"])


@pytest.mark.slow
def test_kill9_of_minigrid_jobs_leaves_no_child_and_resume_continues_exactly(
    tmp_path: Path, wait_until: Callable[..., bool]
) -> None:
    """About 9-13 s (marked slow): two worker processes start (torch imports) and are killed
    with the parent."""
    from xgx.utils.procs import descendants, pid_alive

    frames = 64 * 50
    args = ["--env", EMPTY5, "--algo", "ppo", "xgx", "--seeds", "0", "--frames", str(frames)]
    args += ["--out-dir", str(tmp_path), *MINIGRID_RUN]
    proc = _xgx(["minigrid", *args, "--jobs", "2"])
    runs = [tmp_path / f"{EMPTY5}__{algo}__0" for algo in ("ppo", "xgx")]
    for run in runs:  # latest.pt is written after ckpt/ckpt_*.pt
        _wait_for((run, "latest.pt"), proc, 120)
    children = descendants(proc.pid)
    assert len(children) >= 2
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert wait_until(lambda: not any(pid_alive(c) for c in children), 10.0), "orphans left"
    saved = [torch.load(r / "latest.pt", weights_only=False) for r in runs]
    assert all(0 < s["frames"] < frames for s in saved)
    assert minigrid_main([*args, "--resume"]) == 0
    for run, before in zip(runs, saved, strict=True):
        after = load_checkpoint(run / "latest.pt")
        assert after["frames"] == frames
        assert [r["frames"] for r in after["curve"]] == list(range(64, frames + 1, 64))
        assert _curve_without_timing(after["curve"][: len(before["curve"])]) == (
            _curve_without_timing(before["curve"])
        )
