"""`xgx train` (RL fine-tuning): DD-PPO across processes, the schedule, resume after SIGKILL, bad
checkpoints, preemption. Tiny runs: 32x32 camera, a few updates."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from xgx.algo.distributed import Distributed
from xgx.algo.storage import RolloutStorage
from xgx.bench.train import xgx_command
from xgx.train.rl import actor_lr_at, main
from xgx.train.rl_config import ScheduleConfig

ROOT = Path(__file__).resolve().parents[2]


# what these tests were written for, not `xgx train`'s recipe defaults: a fresh policy, the
# paper's STOP ownership, switch and teacher ratio, no anchor
FRESH_PAPER = [
    "--il-checkpoint", "None",
    "--ppo.anchor-coef", "0",
    "--stop-owner", "explorer",
    "--handover", "xgx",
    "--ppo.teacher-logprob", "executed",
]  # fmt: skip


def tiny_args(
    dataset: str, run_dir: Path, num_envs: int, frames: int = 48, recipe: bool = False
) -> list[str]:
    """A run of a few tiny updates; `recipe`: with `xgx train`'s defaults (the committed IL
    start, stop_owner=exploit, frontier's hand-over, the behaviour ratio, the anchor)."""
    return ([] if recipe else FRESH_PAPER) + [
        "--camera", "32x32",
        "--dataset", dataset,
        "--num-envs", str(num_envs),
        "--vector", "sync",
        "--rollout-steps", "8",
        "--total-frames", str(frames),
        "--run-dir", str(run_dir),
        "--critic-warmup-updates", "1",
        "--actor-ramp-updates", "1",
        "--ppo.num-minibatches", "1",
        "--sync-fraction", "1.0",
        "--record-digests",
        "--no-progress",
    ]  # fmt: skip


def run_xgx(args: list[str], nproc: int = 1, **kw: object) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    cmd = xgx_command(["train", *args], nproc)
    return subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT, **kw)  # type: ignore[call-overload]


@pytest.mark.timeout(300)
def test_two_processes_stay_identical_and_match_one_process(
    small_dataset: str, tmp_path: Path
) -> None:
    """2 processes x 1 env (gloo) vs 1 process x 2 envs on the same episodes and samples.

    On the exploit module's paper rules: with the default rules every step of the first two
    updates is a teacher step, and Adam turns the gradients' reduction-order noise into up to
    4e-6 on 31 of 262144 weights whose gradient is ~0 (same episodes, gradient norms equal to 6
    digits), above this test's float tolerance; the DD-PPO machinery under test is the same."""
    rules = ["--exploit-rules", "paper"]
    two = run_xgx(tiny_args(small_dataset, tmp_path / "two", num_envs=1) + rules, nproc=2)
    assert two.returncode == 0, two.stderr[-2000:]
    one = run_xgx(tiny_args(small_dataset, tmp_path / "one", num_envs=2) + rules)
    assert one.returncode == 0, one.stderr[-2000:]
    d0 = json.loads((tmp_path / "two" / "digests_rank0.json").read_text())
    d1 = json.loads((tmp_path / "two" / "digests_rank1.json").read_text())
    assert len(d0) == 3 and d0 == d1  # bit-identical parameters after every update
    a = torch.load(tmp_path / "one" / "latest.pt", weights_only=False)
    b = torch.load(tmp_path / "two" / "latest.pt", weights_only=False)
    for key, value in a["model"].items():
        torch.testing.assert_close(b["model"][key], value, rtol=1e-4, atol=1e-6)
    assert a["progress"]["frames"] == b["progress"]["frames"] == 48
    assert b["curve"][-1]["episodes"] == a["curve"][-1]["episodes"]
    for row_a, row_b in zip(a["curve"], b["curve"], strict=True):  # the same samples
        assert row_a["teacher_fraction"] == row_b["teacher_fraction"]
        assert row_a["grad_norm"] == pytest.approx(row_b["grad_norm"], rel=1e-5)


@pytest.mark.timeout(300)
def test_sigkill_then_resume_continues_the_step_count_and_curve(
    small_dataset: str, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    args = tiny_args(small_dataset, run, num_envs=1, frames=8 * 40)
    args[args.index("--record-digests")] = "--ckpt-every=2"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(
        xgx_command(["train", *args]), env=env, cwd=ROOT,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    deadline = time.time() + 120
    while time.time() < deadline and not (run / "ckpt" / "ckpt_32.pt").exists():
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = torch.load(run / "latest.pt", weights_only=False)
    saved_update = killed_at["progress"]["update"]
    # killed once ckpt_32 (update 4) was on disk: latest.pt is it, or (killed between the two writes) the
    # one before: at most one checkpoint interval (2 updates) lost
    assert 2 <= saved_update < 40
    resumed = run_xgx([*args, "--resume"])
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    final = torch.load(run / "latest.pt", weights_only=False)
    assert final["progress"]["update"] == 40 and final["progress"]["frames"] == 8 * 40
    # the curve up to the checkpoint is kept as it was, then continues update by update
    assert json.dumps(final["curve"][:saved_update]) == json.dumps(killed_at["curve"])  # NaN-safe
    assert [r["update"] for r in final["curve"]] == list(range(1, 41))


def test_bad_checkpoints_are_one_line_errors(
    small_dataset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "latest.pt").write_bytes(b"garbage")
    args = [*tiny_args(small_dataset, run, num_envs=1), "--resume"]
    assert main(args) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unreadable" in err
    # a checkpoint of another kind (an IL one) or another mode
    torch.save({"kind": "xgx-il", "model": {}, "optimizer": {}, "progress": {}, "train_config": {}},
               run / "latest.pt")  # fmt: skip
    assert main(args) == 1
    assert "'xgx-il' checkpoint" in capsys.readouterr().err
    torch.save({"kind": "xgx-rl", "model": {}, "optimizer": {}, "progress": {},
                "train_config": {"mode": "ppo"}}, run / "latest.pt")  # fmt: skip
    assert main(args) == 1
    assert "--mode ppo" in capsys.readouterr().err


def test_pirlnav_schedule_freezes_then_ramps_the_actor() -> None:
    cfg = ScheduleConfig(critic_warmup_updates=3, actor_ramp_updates=4, actor_lr=1e-4)
    lrs = [actor_lr_at(u, cfg) for u in range(9)]
    assert lrs[:3] == [0.0, 0.0, 0.0]
    assert lrs[3:7] == pytest.approx([2.5e-5, 5e-5, 7.5e-5, 1e-4])
    assert lrs[7:] == [1e-4, 1e-4]


def test_preemption_waits_for_enough_steps_and_processes() -> None:
    class Store:
        def __init__(self) -> None:
            self.values: dict[str, int] = {}

        def add(self, key: str, value: int) -> int:
            self.values[key] = self.values.get(key, 0) + value
            return self.values[key]

    group = Distributed(rank=1, world_size=5, store=Store())
    assert not group.should_preempt(0, 40, 64, 0.6, 0.25)  # nobody finished
    for _ in range(3):
        group.mark_rollout_done(0)
    assert group.should_preempt(0, 40, 64, 0.6, 0.25)  # 3 of 5 >= 0.6
    assert not group.should_preempt(0, 10, 64, 0.6, 0.25)  # fewer than 16 own steps
    assert not group.should_preempt(1, 40, 64, 0.6, 0.25)  # counters are per update
    assert not group.should_preempt(0, 40, 64, 1.0, 0.25)  # sync fraction 1: never


def test_a_preempted_rollout_is_a_prefix_view() -> None:
    obs = {"x": torch.zeros(3, 2)}
    storage = RolloutStorage.allocate(8, 3, obs, (1, 4))
    for t in range(5):
        storage.obs["x"][t + 1] = float(t + 1)
        storage.actions[t] = t
    view = storage.prefix(5)
    assert view.num_steps == 5 and view.obs["x"].shape[0] == 6
    view.after_update()
    assert float(storage.obs["x"][0, 0, 0]) == 5.0  # observation 5 starts the next rollout
    with pytest.raises(ValueError):
        storage.prefix(9)


def test_yaml_config_gives_defaults_and_flags_override(tmp_path: Path) -> None:
    from xgx.train.rl import load_config

    cfg_file = tmp_path / "c.yaml"
    cfg_file.write_text("mode: ppo\nrollout:\n  num_envs: 3\nppo:\n  epochs: 5\n")
    cfg = load_config(["--config", str(cfg_file), "--num-envs", "2"])
    assert (cfg.mode, cfg.rollout.num_envs, cfg.ppo.epochs, cfg.ppo.clip) == ("ppo", 2, 5, 0.2)
    assert cfg.ppo.lr == 2.5e-4  # a group given in part keeps the trainer's own defaults
    cfg_file.write_text("mood: ppo\n")
    with pytest.raises(ValueError, match="mood"):
        load_config(["--config", str(cfg_file)])
    # the committed configs parse; the two fine-tuning runs differ only in mode and folder
    xgx, ppo, scratch = (
        load_config(["--config", str(ROOT / "configs" / f"{name}.yaml")])
        for name in ("finetune_xgx", "finetune_ppo", "scratch_ppo")
    )
    assert (xgx.mode, ppo.mode, scratch.mode) == ("xgx", "ppo", "ppo")
    assert replace(ppo, mode="xgx", run=replace(ppo.run, run_dir=xgx.run.run_dir)) == xgx
    assert scratch.start.il_checkpoint is None
    assert scratch.schedule.total_frames == xgx.schedule.total_frames


def test_an_existing_run_is_refused_and_overwrite_starts_over(
    small_dataset: str, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "curve.csv").write_text("update\n1\n")
    args = tiny_args(small_dataset, run, num_envs=1, frames=16)
    with pytest.raises(ValueError, match="--resume to continue it or --overwrite"):
        main(args)
    assert sorted(p.name for p in run.iterdir()) == ["curve.csv"]  # nothing written, no lock
    assert main([*args, "--overwrite"]) == 0
    state = torch.load(run / "latest.pt", weights_only=False)
    assert state["frames"] == state["progress"]["frames"] == 16
    assert {"python", "numpy", "torch"} <= set(state["rng"])
    assert state["config"]["rollout"]["num_envs"] == 1 and (run / "config.yaml").exists()


def test_resume_by_frames_with_another_env_count_and_its_refusals(
    small_dataset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    first = [*tiny_args(small_dataset, run, num_envs=1, frames=16), "--ckpt-every", "1"]
    assert main(first) == 0  # 2 updates of 8 frames
    assert sorted(p.name for p in (run / "ckpt").iterdir()) == ["ckpt_16.pt", "ckpt_8.pt"]
    capsys.readouterr()
    config = (run / "config.yaml").read_bytes()
    # a setting that defines the policy cannot change: refused by name, nothing rewritten
    assert main([*tiny_args(small_dataset, run, 2, 30), "--resume", "--preset", "paper"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "changed preset (checkpoint 'cpu', now 'paper')" in err
    assert (run / "config.yaml").read_bytes() == config
    # a zero-byte latest.pt: the error names the newest intact checkpoint to resume from
    (run / "latest.pt").write_bytes(b"")
    assert main([*tiny_args(small_dataset, run, 2, 30), "--resume"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"--resume {run / 'ckpt' / 'ckpt_16.pt'}" in err
    # ... which it does; with 2 envs instead of 1 the 14 frames left are 7 steps: exactly 30
    args = [*tiny_args(small_dataset, run, 2, 30), "--resume", str(run / "ckpt" / "ckpt_16.pt")]
    assert main(args) == 0
    state = torch.load(run / "latest.pt", weights_only=False)
    assert [r["frames"] for r in state["curve"]] == [8, 16, 30]
    assert [r["rollout_steps"] for r in state["curve"]] == [8, 8, 7]
    assert state["frames"] == 30 and (run / "ckpt" / "ckpt_30.pt").exists()
    summary = json.loads((run / "summary.json").read_text())
    assert (summary["frames"], summary["total_frames"]) == (30, 30)


@pytest.mark.timeout(300)
@pytest.mark.parametrize("vector", ["sync", pytest.param("async", marks=pytest.mark.slow)])
def test_sigterm_saves_a_checkpoint_and_kill9_leaves_no_env_process(
    small_dataset: str, tmp_path: Path, vector: str
) -> None:
    """SIGTERM: a checkpoint and one line; SIGKILL (`--vector async`, environments in
    subprocesses: about 16 s, marked slow): no environment process outlives the trainer, and
    `--resume` continues the frames exactly (in-process envs: the SIGKILL test above)."""
    from xgx.utils.procs import descendants, pid_alive

    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    for sig in (signal.SIGTERM, signal.SIGKILL) if vector == "async" else (signal.SIGTERM,):
        run = tmp_path / sig.name
        args = tiny_args(small_dataset, run, num_envs=2, frames=16 * 1000)
        args[args.index("sync")] = vector
        args[args.index("--record-digests")] = "--ckpt-every=1"
        proc = subprocess.Popen(
            xgx_command(["train", *args]), env=env, cwd=ROOT, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        deadline = time.time() + 120
        while time.time() < deadline and not (run / "ckpt" / "ckpt_32.pt").exists():
            time.sleep(0.05)
        workers = descendants(proc.pid)
        assert len(workers) >= (2 if vector == "async" else 0)  # the environment processes
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        deadline = time.time() + 10
        while time.time() < deadline and any(pid_alive(w) for w in workers):
            time.sleep(0.05)
        assert not any(pid_alive(w) for w in workers), "orphans left"
        state = torch.load(run / "latest.pt", weights_only=False)
        assert state["frames"] == state["curve"][-1]["frames"] == 16 * len(state["curve"])
        if sig == signal.SIGTERM:
            assert proc.returncode == 128 + signal.SIGTERM
            line = err.strip().splitlines()[-1]
            assert line.startswith("xgx train: stopped by SIGTERM at ") and "Traceback" not in err
            assert f"ckpt_{state['frames']}.pt" in line
        else:  # resumed: the frames continue exactly from the checkpoint
            saved = state["curve"]
            args = tiny_args(small_dataset, run, num_envs=2, frames=state["frames"] + 32)
            assert main([*args, "--resume"]) == 0
            final = torch.load(run / "latest.pt", weights_only=False)
            assert [r["frames"] for r in final["curve"]] == list(
                range(16, state["frames"] + 33, 16)
            )
            assert json.dumps(final["curve"][: len(saved)]) == json.dumps(saved)


SHIPPED = ROOT / "results" / "objectnav" / "xgx_cpu_v1.pt"  # the first shipped agent


@pytest.mark.skipif(not SHIPPED.exists(), reason="the old shipped checkpoint is not here")
def test_older_checkpoints_still_start_and_resume_runs(
    small_dataset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The first shipped agent (written before the configs were grouped) starts a run as an IL
    checkpoint, and a checkpoint with the old flat train_config and no RNG state resumes."""
    run = tmp_path / "run"
    args = [*tiny_args(small_dataset, run, num_envs=1, frames=8), "--il-checkpoint", str(SHIPPED)]
    assert main(args) == 0
    state = torch.load(run / "latest.pt", weights_only=False)
    old = torch.load(SHIPPED, weights_only=False)["train_config"]
    assert "num_envs" in old and "rollout" not in old  # flat
    old.update(il_checkpoint=str(SHIPPED), camera="32x32", exploit_rules="default", seed=0)
    state["train_config"] = old
    for key in ("config", "rng", "frames", "step"):
        del state[key]
    torch.save(state, run / "latest.pt")
    # 'default' in a config written before the clear-line study meant the rules now named
    # 'range': resuming under today's default is a changed teacher, refused by name
    capsys.readouterr()
    assert main([*args, "--total-frames", "16", "--resume"]) == 1
    assert "changed exploit_rules (checkpoint 'range', now 'clear_line')" in capsys.readouterr().err
    args += ["--exploit-rules", "range"]
    assert main([*args, "--total-frames", "16", "--resume"]) == 0  # the last flag wins
    assert torch.load(run / "latest.pt", weights_only=False)["frames"] == 16


def test_the_default_recipe_trains_from_the_committed_start(
    small_dataset: str, tmp_path: Path
) -> None:
    """`xgx train` without flags but the tiny sizes: from the committed IL start, converted to
    stop_owner=exploit in the file, with the anchor, and its checkpoint says so."""
    from xgx.train.rl_config import IL_START

    run = tmp_path / "run"
    assert main(tiny_args(small_dataset, run, num_envs=1, frames=16, recipe=True)) == 0
    state = torch.load(run / "latest.pt", weights_only=False)
    config = state["train_config"]
    assert (config["mode"], state["stop_owner"], config["start"]["il_checkpoint"]) == (
        "xgx", "exploit", IL_START
    )  # fmt: skip
    assert (config["exploit"]["handover"], config["exploit"]["delta_m"]) == ("frontier", 5.0)
    assert (config["ppo"]["teacher_logprob"], config["ppo"]["anchor_coef"]) == ("behaviour", 0.5)
    assert [r["update"] for r in state["curve"]] == [1, 2]
    assert all(r["anchor_kl"] >= 0.0 for r in state["curve"])


@pytest.mark.timeout(300)
def test_max_minutes_stops_with_a_checkpoint_and_resume_finishes(
    small_dataset: str, tmp_path: Path
) -> None:
    """A run longer than one invocation: the first stops after its first update (a limit of
    ~0 minutes), saved and unfinished; `--resume` without the limit runs to the budget."""
    run = tmp_path / "run"
    args = tiny_args(small_dataset, run, num_envs=1, frames=8 * 4)
    first = run_xgx([*args, "--max-minutes", "1e-6"])
    assert first.returncode == 0, first.stderr[-2000:]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["finished"] is False and summary["frames"] == 8
    assert torch.load(run / "latest.pt", weights_only=False)["progress"]["update"] == 1
    second = run_xgx([*args, "--resume"])
    assert second.returncode == 0, second.stderr[-2000:]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["finished"] is True and summary["frames"] == 8 * 4
    final = torch.load(run / "latest.pt", weights_only=False)
    assert [r["update"] for r in final["curve"]] == [1, 2, 3, 4]
