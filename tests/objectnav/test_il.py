"""`xgx il` end to end on tiny recorded demonstrations: it overfits, resumes exactly, refuses a
bad checkpoint, and its checkpoint drives an agent (alone and with the exploit module)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.eval.objectnav import run_episode
from xgx.policy.stop import StopOwnerError
from xgx.task.spec import STOP
from xgx.train.demos import DemosConfig, record
from xgx.train.il import ILConfig, main, train


@pytest.fixture(scope="module")
def demos_dir(small_dataset: str, tmp_path_factory: pytest.TempPathFactory) -> str:
    out = tmp_path_factory.mktemp("demos") / "sp"
    record(
        DemosConfig(
            expert="shortest_path",
            dataset=small_dataset,
            episodes=5,
            camera="32x32",
            out_dir=str(out),
            episodes_per_chunk=5,
            progress=False,
        )
    )
    return str(out)


def tiny(demos: str, run_dir: Path, **kw: object) -> ILConfig:
    base = dict(
        demos=demos,
        run_dir=str(run_dir),
        image_hw=(32, 32),
        hidden_size=128,
        num_streams=5,
        chunk_len=16,
        val_fraction=0.0,
        val_every=10,
        ckpt_every=10,
        threads=1,
        progress=False,
        lr=1e-3,
    )
    base.update(kw)
    return ILConfig(**base)  # type: ignore[arg-type]


@pytest.mark.timeout(240)
def test_bc_overfits_five_demonstrations(demos_dir: str, tmp_path: Path) -> None:
    summary = train(tiny(demos_dir, tmp_path / "run", epochs=100.0, val_every=20))
    assert summary["train_episodes"] == 5
    assert summary["final"]["accuracy"] >= 0.95, summary["final"]
    assert (tmp_path / "run" / "curve.png").exists() and (tmp_path / "run" / "latest.pt").exists()


def test_resume_continues_the_same_run(demos_dir: str, tmp_path: Path) -> None:
    straight = train(tiny(demos_dir, tmp_path / "a", epochs=4.0))
    run_b = tmp_path / "b"
    train(tiny(demos_dir, run_b, epochs=4.0))
    # as if killed after the first checkpoint: only ckpt_10 survives
    total = straight["updates"]
    assert total > 10
    shutil.copyfile(run_b / "ckpt" / "ckpt_10.pt", run_b / "latest.pt")
    resumed = train(tiny(demos_dir, run_b, epochs=4.0, resume=True))
    assert resumed["updates"] == total and resumed["frames"] == straight["frames"]
    a = torch.load(tmp_path / "a" / "latest.pt", weights_only=False)["model"]
    b = torch.load(run_b / "latest.pt", weights_only=False)["model"]
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=1e-6)
    assert [r["loss"] for r in straight_curve(tmp_path / "a")] == pytest.approx(
        [r["loss"] for r in straight_curve(run_b)], rel=1e-5
    )


def test_extra_folders_add_their_episodes_and_are_fixed_on_resume(
    demos_dir: str, tmp_path: Path
) -> None:
    from xgx.utils.checkpoint import CheckpointError

    run = tmp_path / "run"
    summary = train(tiny(demos_dir, run, epochs=1.0, extra_demos=[demos_dir]))
    assert summary["train_episodes"] == 10 and summary["demo_folders"] == [demos_dir] * 2
    with pytest.raises(CheckpointError, match="changed extra_demos"):
        train(tiny(demos_dir, run, epochs=2.0, resume="latest"))


def test_run_folder_rules_overwrite_resume_refusals(demos_dir: str, tmp_path: Path) -> None:
    from xgx.utils.checkpoint import CheckpointError
    from xgx.utils.runs import RunDirError

    run = tmp_path / "run"
    first = train(tiny(demos_dir, run, epochs=4.0))
    assert first["updates"] > 10 and (run / "config.yaml").exists()
    state = torch.load(run / "latest.pt", weights_only=False)
    assert {"python", "numpy", "torch"} <= set(state["rng"]) and state["frames"] > 0
    with pytest.raises(RunDirError, match="--resume to continue it or --overwrite"):
        train(tiny(demos_dir, run, epochs=4.0))
    config = (run / "config.yaml").read_bytes()
    with pytest.raises(CheckpointError, match=r"changed hidden_size \(checkpoint 128, now 64\)"):
        train(tiny(demos_dir, run, epochs=8.0, hidden_size=64, resume="latest"))
    with pytest.raises(CheckpointError, match="changed num_streams"):
        train(tiny(demos_dir, run, epochs=8.0, num_streams=4, resume="latest"))
    assert (run / "config.yaml").read_bytes() == config
    (run / "latest.pt").write_bytes(b"")  # zero bytes: the error names the intact checkpoint
    newest = max((run / "ckpt").glob("ckpt_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    with pytest.raises(CheckpointError, match=f"--resume {newest}"):
        train(tiny(demos_dir, run, epochs=4.0, resume="latest"))
    resumed = train(tiny(demos_dir, run, epochs=4.0, resume=str(newest)))
    assert resumed["updates"] == first["updates"]
    again = train(tiny(demos_dir, run, epochs=1.0, overwrite=True))
    assert again["updates"] < first["updates"]  # started over


def straight_curve(run_dir: Path) -> list[dict[str, float]]:
    curve: list[dict[str, float]] = torch.load(run_dir / "latest.pt", weights_only=False)["curve"]
    return curve


def test_a_corrupt_checkpoint_is_one_line_error(
    demos_dir: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "latest.pt").write_bytes(b"not a checkpoint")
    args = ["--demos", demos_dir, "--run-dir", str(run), "--resume", "--no-progress"]
    assert main(args) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unreadable" in err and "latest.pt" in err


def test_the_checkpoint_drives_an_agent(small_dataset: str, demos_dir: str, tmp_path: Path) -> None:
    from xgx.agents.registry import make_agent

    train(tiny(demos_dir, tmp_path / "run", epochs=1.0))
    env = ObjectNavEnv(dataset_path=small_dataset, camera="32x32", max_steps=40)
    env.reset(seed=0)
    ckpt = str(tmp_path / "run" / "latest.pt")
    for exploit in (False, True):
        agent = make_agent("policy", env, checkpoint=ckpt, exploit=exploit, seed=3)
        record = run_episode(env, agent, 0)
        assert 1 <= record["num_steps"] <= 40
        if exploit:
            assert "exploit_steps" in record
    # the exported (shipped) policy acts exactly as the checkpoint it came from
    from xgx.agents.policy_agent import export_policy

    slim = export_policy(ckpt, tmp_path / "slim.pt")
    assert slim.stat().st_size < Path(ckpt).stat().st_size
    a = run_episode(env, make_agent("policy", env, checkpoint=ckpt, seed=5), 0, keep_trace=True)
    b = run_episode(env, make_agent("policy", env, checkpoint=str(slim), seed=5), 0, True)
    assert (
        a["trace"]["action"] == b["trace"]["action"] and a["trace"]["probs"] == b["trace"]["probs"]
    )
    # an explicit conversion written into the export: it runs under stop_owner=exploit without
    # convert_stop (the exploit module on by default, as only it stops) and acts exactly as the
    # conversion asked for at run time; the checkpoint itself still refuses without it
    conv = export_policy(ckpt, tmp_path / "conv.pt", convert_stop_to="exploit")
    state = torch.load(conv, map_location="cpu", weights_only=False)
    assert (state["stop_owner"], state["stop_owner_converted_from"]) == ("exploit", "explorer")
    c = run_episode(env, make_agent("policy", env, checkpoint=str(conv), seed=5), 0, True)
    asked = make_agent("policy", env, checkpoint=ckpt, stop_owner="exploit", convert_stop=True,
                       exploit=True, seed=5)  # fmt: skip
    d = run_episode(env, asked, 0, True)
    assert "exploit_steps" in c and c["trace"] == d["trace"]
    assert c["trace"]["probs"] and all(row[STOP] == 0.0 for row in c["trace"]["probs"])
    with pytest.raises(ValueError, match="only the exploit module stops, so exploit=true"):
        make_agent("policy", env, checkpoint=str(conv), exploit=False)
    with pytest.raises(StopOwnerError, match="trained with stop_owner=explorer, not exploit"):
        make_agent("policy", env, checkpoint=ckpt, stop_owner="exploit")
    # the switch can see the goal through a segmenter instead of the simulator's labels
    agent = make_agent(
        "policy", env, checkpoint=ckpt, exploit=True, segmenter="test_il:everything_is_the_goal"
    )
    assert isinstance(agent.segmenter, EverythingIsTheGoal)
    EverythingIsTheGoal.goal = env.episodes[0].category_id
    record = run_episode(env, agent, 0)
    assert record["perceived_goal_seen"] is True and agent.segmenter.calls == record["num_steps"]
    assert agent.evidence.cfg.goal_evidence  # the segmenter's pixels count once confirmed
    raw = make_agent("policy", env, checkpoint=ckpt, exploit=True, goal_evidence=False,
                     segmenter="test_il:everything_is_the_goal")  # fmt: skip
    assert not raw.evidence.cfg.goal_evidence
    with pytest.raises(ValueError, match="needs exploit=true"):
        make_agent("policy", env, checkpoint=ckpt, segmenter="test_il:everything_is_the_goal")


class EverythingIsTheGoal:
    """A segmenter that labels every pixel with the episode's goal category."""

    goal = 0

    def __init__(self) -> None:
        self.calls = 0

    def predict(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.full(rgb.shape[:2], EverythingIsTheGoal.goal, np.int32)


def everything_is_the_goal() -> EverythingIsTheGoal:
    return EverythingIsTheGoal()


@pytest.mark.timeout(300)
def test_stop_owner_exploit_through_bc_inference_and_rl_start(
    small_dataset: str, demos_dir: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """BC under `stop_owner=exploit` has no STOP target and a head whose STOP probability is 0;
    the checkpoint says so; an agent or an RL run asking for another ownership gets a one-line
    error, and the conversion is explicit."""
    from xgx.agents.registry import make_agent
    from xgx.policy.stop import StopOwnerError
    from xgx.train import rl
    from xgx.train.demos import load_demos

    summary = train(tiny(demos_dir, tmp_path / "run", epochs=2.0, stop_owner="exploit"))
    actions = load_demos(demos_dir, (32, 32)).action
    assert summary["stop_owner"] == "exploit"
    assert summary["target_steps"] == int((actions != 0).sum()) == len(actions) - 5  # 5 STOPs
    ckpt = tmp_path / "run" / "latest.pt"
    assert torch.load(ckpt, weights_only=False)["stop_owner"] == "exploit"
    env = ObjectNavEnv(dataset_path=small_dataset, camera="32x32", max_steps=30)
    env.reset(seed=0)
    agent = make_agent("policy", env, checkpoint=str(ckpt), exploit=True, seed=1)
    record = run_episode(env, agent, 0, keep_trace=True)
    assert agent.stop_owner == "exploit"
    probs = record["trace"]["probs"]
    assert probs and all(p[0] == 0.0 for p in probs)  # the explorer's P(STOP), every step
    with pytest.raises(StopOwnerError, match="has no STOP"):
        make_agent("policy", env, checkpoint=str(ckpt), exploit=True, explorer_stop=True)
    with pytest.raises(ValueError, match="exploit=true"):
        make_agent("policy", env, checkpoint=str(ckpt), exploit=False)
    # xgx train from it: the run's ownership must match, or be converted explicitly
    args = ["--il-checkpoint", str(ckpt), "--camera", "32x32", "--dataset", small_dataset,
            "--num-envs", "1", "--vector", "sync", "--rollout-steps", "4", "--total-frames", "8",
            "--critic-warmup-updates", "0", "--ppo.num-minibatches", "1", "--no-progress"]  # fmt: skip
    assert rl.main([*args, "--run-dir", str(tmp_path / "rl0"), "--stop-owner", "explorer"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "stop_owner=exploit, not explorer" in err
    assert rl.main([*args, "--run-dir", str(tmp_path / "rl1")]) == 0  # exploit: the default
    rl_ckpt = torch.load(tmp_path / "rl1" / "latest.pt", weights_only=False)
    assert rl_ckpt["stop_owner"] == "exploit"
    assert json.loads((tmp_path / "rl1" / "summary.json").read_text())["stop_owner"] == "exploit"
    converted = tmp_path / "rl2"
    assert (
        rl.main([*args, "--run-dir", str(converted), "--stop-owner", "explorer", "--convert-stop"])
        == 0
    )
    assert torch.load(converted / "latest.pt", weights_only=False)["stop_owner"] == "explorer"
