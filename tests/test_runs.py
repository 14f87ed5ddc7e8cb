"""The run-folder helper (`xgx.utils.runs`): refusal, overwrite, the lock (live and stale),
corrupt checkpoints, atomic records, TensorBoard tags, children that die with their parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from xgx.utils.checkpoint import CheckpointError, write_checkpoint
from xgx.utils.procs import StopFlag, descendants, pid_alive, stop_on_signals
from xgx.utils.runlog import tag
from xgx.utils.runs import LOCK_NAME, RunDir, RunDirError, read_jsonl, write_csv, write_json

ROOT = Path(__file__).resolve().parents[1]


def python(code: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_a_non_empty_folder_is_refused_unless_resume_or_overwrite(tmp_path: Path) -> None:
    run = tmp_path / "run"
    with RunDir.open(run):  # a new folder: fine, and left empty but for nothing
        pass
    assert not (run / LOCK_NAME).exists()  # released
    (run / "curve.csv").write_text("update\n1\n")
    with pytest.raises(RunDirError, match="--resume to continue it or --overwrite"):
        RunDir.open(run)
    assert (run / "curve.csv").exists()  # a refusal touches nothing
    with RunDir.open(run, resume=True) as r:
        assert r.resume_checkpoint() is None  # nothing to resume from: a fresh start
    assert (run / "curve.csv").exists()
    with RunDir.open(run, overwrite=True):
        assert sorted(p.name for p in run.iterdir()) == [LOCK_NAME]
    with pytest.raises(RunDirError, match="exclude each other"):
        RunDir.open(run, resume=True, overwrite=True)


def test_a_second_process_is_refused_while_the_first_holds_the_lock(tmp_path: Path) -> None:
    run = tmp_path / "run"
    holder = python(
        f"""
        import sys, time
        from xgx.utils.runs import RunDir
        with RunDir.open({str(run)!r}):
            print("locked", flush=True)
            time.sleep(60)
        """
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        for kw in ({}, {"resume": True}, {"overwrite": True}):
            with pytest.raises(RunDirError, match=f"in use by process {holder.pid}"):
                RunDir.open(run, **kw)  # type: ignore[arg-type]
        # the refused --overwrite deleted nothing: the lock is still the holder's
        assert (run / LOCK_NAME).read_text().split()[0] == str(holder.pid)
    finally:
        holder.kill()
        holder.wait()
    # killed with SIGKILL: its lock file stays, names a dead process, and is taken over
    assert (run / LOCK_NAME).exists()
    with RunDir.open(run, resume=True):
        assert (run / LOCK_NAME).read_text().split()[0] == str(os.getpid())


def test_a_stale_lock_of_a_dead_pid_is_taken_over(tmp_path: Path) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    run = tmp_path / "run"
    run.mkdir()
    (run / LOCK_NAME).write_text(f"{dead.pid} 12345\n")
    (run / "config.yaml").write_text("{}\n")
    with RunDir.open(run, resume=True):
        assert (run / LOCK_NAME).read_text().split()[0] == str(os.getpid())
    # a live pid with another start time is a reused pid, not the owner: taken over too
    (run / LOCK_NAME).write_text(f"{os.getppid()} 0\n")
    with RunDir.open(run, resume=True):
        pass


def test_a_corrupt_latest_names_the_newest_intact_checkpoint(tmp_path: Path) -> None:
    run = tmp_path / "run"
    for frames in (256, 512, 768):
        write_checkpoint(run, {"model": {}, "frames": frames}, frames)
    (run / "ckpt" / "ckpt_768.pt").write_bytes(b"")  # killed while writing (say)
    (run / "latest.pt").write_bytes(b"")
    with RunDir.open(run, resume=True) as r, pytest.raises(CheckpointError) as err:
        r.load_resume({"model"})
    message = str(err.value)
    assert "latest.pt is unreadable" in message and len(message.splitlines()) == 1
    assert f"--resume {run / 'ckpt' / 'ckpt_512.pt'}" in message
    with RunDir.open(run, resume=str(run / "ckpt" / "ckpt_512.pt")) as r:
        assert r.load_resume({"model"})["frames"] == 512
    with pytest.raises(CheckpointError, match="does not exist"):
        RunDir.open(run, resume=str(tmp_path / "nope.pt")).resume_checkpoint()


def test_records_are_written_whole(tmp_path: Path) -> None:
    write_json(tmp_path / "summary.json", {"a": 1})
    write_csv(tmp_path / "curve.csv", [{"update": 1, "x": 2.0}, {"update": 2, "y": 3}])
    assert (tmp_path / "curve.csv").read_text().splitlines() == ["update,x,y", "1,2.0,", "2,,3"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curve.csv", "summary.json"]  # no tmp
    jsonl = tmp_path / "episodes.jsonl"
    jsonl.write_text('{"episode_index": 0}\n{"episode_index": 1}\n{"episode_ind')  # killed
    assert read_jsonl(jsonl) == [{"episode_index": 0}, {"episode_index": 1}]


def test_tensorboard_tags_come_in_four_families() -> None:
    assert [tag(k) for k in ("policy_loss", "clipfrac", "teacher_approx_kl", "grad_norm")] == [
        "losses/policy_loss",
        "losses/clipfrac",
        "losses/teacher_approx_kl",
        "losses/grad_norm",
    ]
    assert tag("episode_success") == "charts/episode_success"
    assert tag("train_return") == "charts/train_return"
    assert tag("eval_spl") == "eval/spl" and tag("val_loss") == "eval/val_loss"
    assert tag("steps_per_s") == "train/steps_per_s" and tag("actor_lr") == "train/actor_lr"


def test_signals_set_the_flag_and_handlers_are_restored(wait_until: Callable[..., bool]) -> None:
    before = signal.getsignal(signal.SIGTERM)
    with stop_on_signals() as stop:
        assert not stop
        os.kill(os.getpid(), signal.SIGTERM)
        assert wait_until(lambda: bool(stop), 2.0) and stop.name == "SIGTERM"
    assert signal.getsignal(signal.SIGTERM) == before
    polled = StopFlag(poll=lambda: True)  # a worker's flag, set by its parent's event
    assert polled and polled.signum == signal.SIGTERM


def test_descendants_are_found(wait_until: Callable[..., bool]) -> None:
    proc = python(
        "import subprocess, sys, time; subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)']); time.sleep(30)"
    )
    try:
        assert wait_until(lambda: len(descendants(proc.pid)) == 1, 10.0)
        assert proc.pid in descendants(os.getpid())
    finally:
        for pid in descendants(proc.pid):
            os.kill(pid, signal.SIGKILL)
        proc.kill()
        proc.wait()


def test_a_child_dies_with_its_parent_on_sigkill(wait_until: Callable[..., bool]) -> None:
    parent = python(
        """
        import os, subprocess, sys, time
        child = subprocess.Popen([sys.executable, "-c",
            "import os, time; from xgx.utils.procs import die_with_parent; "
            f"die_with_parent({os.getpid()}); print('armed', flush=True); time.sleep(60)"],
            stdout=subprocess.PIPE, text=True)
        assert child.stdout.readline().strip() == "armed"
        print(child.pid, flush=True)
        time.sleep(60)
        """
    )
    try:
        assert parent.stdout is not None
        child = int(parent.stdout.readline())
        assert pid_alive(child)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        assert wait_until(lambda: not pid_alive(child), 5.0), f"child {child} outlived its parent"
    finally:
        parent.kill()
        parent.wait()


def test_checkpoint_state_holds_the_random_streams() -> None:
    from xgx.utils.checkpoint import checkpoint_state, rng_state, set_rng_state

    model = torch.nn.Linear(2, 2)
    opt = torch.optim.Adam(model.parameters())
    state = checkpoint_state("k", "0", {"a": 1}, model, opt, step=3, frames=30, extra=1)
    assert {"kind", "version", "config", "model", "optimizer", "step", "frames", "rng"} <= set(
        state
    )
    assert {"python", "numpy", "torch"} <= set(state["rng"])
    import random

    import numpy as np

    a = (random.random(), float(np.random.rand()), float(torch.rand(1)))
    set_rng_state(state["rng"])
    assert (random.random(), float(np.random.rand()), float(torch.rand(1))) == a
    assert set(rng_state()) >= {"python", "numpy", "torch"}
