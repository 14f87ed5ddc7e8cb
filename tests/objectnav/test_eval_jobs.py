"""`xgx eval --jobs N`: the same per-episode records and summary as one process, in episode
order; the run folder's rules hold; workers stop with the parent (a signal, or SIGKILL)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from xgx.eval import objectnav
from xgx.utils.procs import descendants, pid_alive
from xgx.utils.runs import RunDirError

ROOT = Path(__file__).resolve().parents[2]
TIMING = ("seconds", "steps_per_s", "command", "out_dir", "jobs")
SLOW_CAMERA = "320x240"
"""episodes that last long enough to be interrupted"""


def _eval(small_dataset: str, out: Path, *extra: str, camera: str = "48x36") -> list[str]:
    return [
        "--agent",
        "exploit_lastmile",
        "--dataset",
        small_dataset,
        "--camera",
        camera,
        "--no-progress",
        "--json",
        "--out-dir",
        str(out),
        *extra,
    ]


def test_jobs_2_equals_jobs_1(small_dataset: str, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    one, two = tmp_path / "one", tmp_path / "two"
    assert objectnav.main(_eval(small_dataset, one, "--episodes", "5")) == 0
    assert objectnav.main(_eval(small_dataset, two, "--episodes", "5", "--jobs", "2")) == 0
    lines = (two / "episodes.jsonl").read_text().splitlines()
    assert lines == (one / "episodes.jsonl").read_text().splitlines()  # byte for byte, in order
    assert [json.loads(r)["episode_index"] for r in lines] == list(range(5))
    summaries = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [s["jobs"] for s in summaries] == [1, 2]
    a, b = ({k: v for k, v in s.items() if k not in TIMING} for s in summaries)
    assert a == b
    assert json.loads((two / "summary.json").read_text())["success"] == summaries[1]["success"]
    with pytest.raises(RunDirError):  # the folder's rules hold for --jobs: no silent overwrite
        objectnav.main(_eval(small_dataset, two, "--episodes", "5", "--jobs", "2"))


def test_blocks_are_contiguous_and_cover_the_episodes() -> None:
    assert objectnav.blocks(list(range(7)), 3) == [[0, 1, 2], [3, 4], [5, 6]]
    assert objectnav.blocks([1, 4, 5], 5) == [[1], [4], [5]]
    with pytest.raises(ValueError, match="--jobs"):
        objectnav.main(["--jobs", "0"])


def _launch(small_dataset: str, out: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    code = "import sys; from xgx.eval.objectnav import main; sys.exit(main(sys.argv[1:]))"
    args = _eval(small_dataset, out, "--jobs", "2", camera=SLOW_CAMERA)
    return subprocess.Popen(
        [sys.executable, "-c", code, *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGINT", "SIGKILL"])
def test_workers_stop_with_the_parent(
    small_dataset: str, tmp_path: Path, how: str, wait_until: Callable[..., bool]
) -> None:
    """SIGINT: the parent stops its workers, keeps the records on disk and says so in one
    line (exit 130); SIGKILL: the workers die with it. ~10 s each."""
    proc = _launch(small_dataset, tmp_path / "run")
    try:
        assert wait_until(lambda: len(descendants(proc.pid)) >= 2, 30.0), "workers never started"
        workers = descendants(proc.pid)
        proc.send_signal(getattr(signal, how))
        proc.wait(timeout=30)
        assert wait_until(lambda: not any(pid_alive(p) for p in workers), 10.0), "a worker outlived"
        if how == "SIGINT":
            assert proc.returncode == 128 + signal.SIGINT
            assert proc.stderr is not None
            assert "stopped by SIGINT" in proc.stderr.read()
            run = tmp_path / "run"
            args = _eval(small_dataset, run, "--resume", "--jobs", "2", camera=SLOW_CAMERA)
            assert objectnav.main(args) == 0
            records = [json.loads(r) for r in (run / "episodes.jsonl").read_text().splitlines()]
            assert [r["episode_index"] for r in records] == list(range(8))
    finally:
        proc.kill()
        proc.wait()


def test_a_sampling_agent_gives_the_same_records_with_jobs_2(
    small_dataset: str, tmp_path: Path
) -> None:
    """`--agent random` samples every action: each episode draws from its own stream
    (`seed_episode`), so the second block's records do not depend on the first block's."""
    args = ["--agent", "random", "--agent-option", "p_stop=0.05", "--dataset", small_dataset]
    args += ["--camera", "32x32", "--episodes", "4", "--no-progress"]
    one, two = tmp_path / "one", tmp_path / "two"
    assert objectnav.main([*args, "--out-dir", str(one)]) == 0
    assert objectnav.main([*args, "--out-dir", str(two), "--jobs", "2"]) == 0
    records = (two / "episodes.jsonl").read_text().splitlines()
    assert records == (one / "episodes.jsonl").read_text().splitlines()
    steps = [json.loads(r)["num_steps"] for r in records]
    assert len(set(steps)) > 1  # the agent really sampled: the episodes differ


def test_episode_streams_depend_on_seed_and_index_only() -> None:
    from xgx.agents.registry import RandomAgent
    from xgx.utils.seeding import episode_seed

    assert episode_seed(0, 3) == episode_seed(0, 3)
    assert len({episode_seed(s, k) for s in range(3) for k in range(50)}) == 150
    a, b = RandomAgent(None, seed=7), RandomAgent(None, seed=7)
    a.seed_episode(0)
    first = [a.act({}) for _ in range(20)]  # episode 0 consumes draws from a's stream
    a.seed_episode(5)
    b.seed_episode(5)
    assert [a.act({}) for _ in range(30)] == [b.act({}) for _ in range(30)]
    assert first != [b.act({}) for _ in range(20)]


PLUGIN = '''
"""An agent of a test's own, for `--agent plugin_agent:make`."""
import faulthandler


class Agent:
    def __init__(self, env, crash_at: int = -1) -> None:
        self.crash_at, self.index = crash_at, -1

    def seed_episode(self, index: int) -> None:
        self.index = index

    def reset(self) -> None:
        pass

    def act(self, obs) -> int:
        if self.index == self.crash_at:
            faulthandler._sigsegv()  # what a bug in native code does to the process
        return 0  # STOP


def make(env, crash_at: int = -1) -> Agent:
    return Agent(env, crash_at)
'''


@pytest.fixture
def plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """The module above on the path of this process and of the workers it spawns."""
    (tmp_path / "plugin_agent.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), *sys.path]))
    return "plugin_agent:make"


def test_an_agent_of_ones_own_runs_by_module_path(
    small_dataset: str, tmp_path: Path, plugin: str
) -> None:
    out = tmp_path / "own"
    args = ["--agent", plugin, "--dataset", small_dataset, "--camera", "32x32"]
    assert objectnav.main([*args, "--episodes", "2", "--no-progress", "--out-dir", str(out)]) == 0
    records = [json.loads(r) for r in (out / "episodes.jsonl").read_text().splitlines()]
    assert [(r["episode_index"], r["num_steps"]) for r in records] == [(0, 1), (1, 1)]
    for bad, message in [
        ("no_such_module:make", "cannot import no_such_module"),
        ("plugin_agent:nothing", "plugin_agent has no factory 'nothing'"),
        ("nothing", "unknown agent 'nothing'"),
    ]:
        with pytest.raises(ValueError, match=message):
            objectnav.main(["--agent", bad, "--dataset", small_dataset, "--episodes", "1"])


def test_a_worker_that_segfaults_is_reported_with_its_episode_and_stack(
    small_dataset: str, tmp_path: Path, plugin: str
) -> None:
    """A fatal signal in a worker (here a deliberate segfault in episode 1, the second of the
    first worker's block) stops the evaluation with the episode it was running and its Python
    stack; the records before it stay on disk for --resume."""
    out = tmp_path / "crash"
    args = ["--agent", plugin, "--agent-option", "crash_at=1", "--dataset", small_dataset]
    args += ["--camera", "32x32", "--episodes", "4", "--jobs", "2", "--no-progress"]
    with pytest.raises(RuntimeError) as caught:
        objectnav.main([*args, "--out-dir", str(out)])
    message = str(caught.value)
    assert message.startswith(
        "xgx eval: worker xgx-eval-0 died (exit code -11, SIGSEGV) in episode 1"
    )
    assert "its Python stack at the fault" in message and "in act" in message
    assert message.endswith("the records before it are kept: --resume evaluates the rest")
    records = [json.loads(r) for r in (out / "episodes.jsonl").read_text().splitlines()]
    assert 0 in [r["episode_index"] for r in records] and 1 not in [
        r["episode_index"] for r in records
    ]


def test_a_worker_death_names_its_signal_and_episode() -> None:
    text = objectnav.worker_death("xgx-eval-1", -9, [4, 5, 6], {4}, "")
    assert text == (
        "xgx eval: worker xgx-eval-1 died (exit code -9, SIGKILL) in episode 5; "
        "the records before it are kept: --resume evaluates the rest"
    )
    assert "(exit code 3) in episode 4;" in objectnav.worker_death("w", 3, [4], set(), "")
