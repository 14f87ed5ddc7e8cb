"""`xgx eval`'s output folder: refused when it holds results, locked while an evaluation runs,
resumed episode by episode, and a summary that names what was evaluated (hashes, rules)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest
import torch
import yaml

from xgx.eval.objectnav import main
from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.utils.hashing import file_sha256
from xgx.utils.runs import RunDir, RunDirError


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pcfg = PolicyConfig(image_hw=(32, 32), hidden_size=16)
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("policy") / "policy.pt"
    torch.save(
        {"model": build_objectnav_policy(pcfg).state_dict(), "policy_config": asdict(pcfg)}, path
    )
    return path


def test_eval_folder_refused_locked_resumed_and_summary_names_its_inputs(
    small_dataset: str, tiny_checkpoint: Path, tmp_path: Path
) -> None:
    out = tmp_path / "eval"
    args = ["--agent", "policy", "--agent-option", f"checkpoint={tiny_checkpoint}"]
    args += ["--dataset", small_dataset, "--episodes", "3", "--camera", "32x32"]
    args += ["--no-progress", "--json", "--out-dir", str(out)]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["checkpoint_sha256"] == file_sha256(tiny_checkpoint)
    assert summary["dataset_sha256"] == file_sha256(small_dataset)
    assert summary["exploit_rules"] == "clear_line" and summary["episodes"] == 3  # resolved
    assert summary["policy_runtime"] == "onnxruntime"  # a checkpoint's default
    records = (out / "episodes.jsonl").read_text().splitlines()
    assert len(records) == 3
    # the folder holds results: refused, and nothing is touched
    with pytest.raises(RunDirError, match="--resume to continue it or --overwrite"):
        main(args)
    # another evaluation into it while one runs: refused by the lock
    with RunDir.open(out, resume=True), pytest.raises(RunDirError, match="in use by process"):
        main([*args, "--resume"])
    # killed during the third episode's record: --resume keeps the two whole ones, runs one
    (out / "episodes.jsonl").write_text("\n".join(records[:2]) + "\n" + records[2][:40])
    (out / "summary.json").unlink()
    assert main([*args, "--resume"]) == 0
    resumed = (out / "episodes.jsonl").read_text().splitlines()
    assert resumed[:2] == records[:2] and len(resumed) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 3 and summary["resumed_episodes"] == 2
    # resuming a finished evaluation runs nothing and keeps its summary, timing included
    before = (out / "summary.json").read_text()
    assert main([*args, "--resume"]) == 0
    assert (out / "summary.json").read_text() == before
    # resuming with another agent option is refused by name
    other = [*args[:4], "deterministic=true", *args[4:], "--resume"]  # one more KEY=VALUE
    with pytest.raises(RuntimeError, match="changed agent_options"):
        main(other)
    # a folder written before the clear-line study said 'default' for the rules now named
    # 'range': it is not continued under today's default (refused by name)
    saved = yaml.safe_load((out / "config.yaml").read_text())
    (out / "config.yaml").write_text(yaml.safe_dump({**saved, "exploit_rules": "default"}))
    with pytest.raises(RuntimeError, match="changed exploit_rules .checkpoint 'range', now 'clear"):
        main([*args, "--resume"])
    assert main([*args, "--overwrite", "--episodes", "1"]) == 0
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 1


def test_more_episodes_than_the_file_holds_is_refused(small_dataset: str) -> None:
    """`--episodes N` beyond the file is an error naming the file and its size, not a silently
    shorter evaluation (`--split val` is the 200-episode file)."""
    from xgx.envs.objectnav import dataset as ds

    n = len(ds.load(small_dataset))
    with pytest.raises(ValueError, match=f"holds {n} episodes"):
        main(["--agent", "shortest_path", "--dataset", small_dataset, "--episodes", str(n + 1)])


def test_a_learned_segmenter_is_named_by_its_hash_and_fixed_on_resume(
    small_dataset: str, tiny_checkpoint: Path, tmp_path: Path
) -> None:
    """The summary records the learned segmenter's sha256 (a re-export keeps its path, and a
    recorded operating point changes the file); resuming with another segmenter file is refused."""
    from xgx.perception.model import ModelConfig, RedNetLite
    from xgx.perception.segmenter import write_operating_point

    seg = tmp_path / "seg.pt"
    torch.manual_seed(0)
    frames = {"split": "train", "houses": 1, "first_house": None, "width": 32, "height": 32}
    config = {"model": {"widths": [8, 16, 16], "groups": 4}, "frames": frames}
    model = RedNetLite(ModelConfig(widths=(8, 16, 16), groups=4))
    torch.save({"version": "test", "config": config, "model": model.state_dict(), "step": 1}, seg)
    out = tmp_path / "eval"
    options = [f"checkpoint={tiny_checkpoint}", "exploit=true", f"segmenter={seg}"]
    args = ["--agent", "policy", "--agent-option", *options, "--dataset", small_dataset]
    args += ["--episodes", "1", "--camera", "32x32", "--no-progress", "--json"]
    args += ["--out-dir", str(out)]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["segmenter_sha256"] == file_sha256(seg)
    assert summary["checkpoint_sha256"] == file_sha256(tiny_checkpoint)
    point = {"threshold": 0.7, "min_component_pixels": 0, "goal_evidence": True}
    point |= {
        "confirm_frames": 2,
        "confirm_probability": 0.9,
        "verify_steps": 0,
        "goal_erode_px": 0,
        "chosen_on": {},
    }
    point |= {"criterion": "test", "command": "test", "success": 0.0, "spl": 0.0}
    write_operating_point(seg, point)
    with pytest.raises(RuntimeError, match="changed segmenter_sha256"):
        main([*args, "--resume", "--episodes", "2"])
    # without a learned segmenter there is no hash to record
    assert main([*args[:3], options[0], *args[6:], "--overwrite"]) == 0
    assert json.loads((out / "summary.json").read_text())["segmenter_sha256"] is None
    eager = [*args[:3], options[0], "policy_runtime=eager", *args[6:], "--overwrite"]
    assert main(eager) == 0
    assert json.loads((out / "summary.json").read_text())["policy_runtime"] == "eager"


def test_the_summary_names_the_rules_an_agent_runs_with(small_dataset: str) -> None:
    """The exploit rules are recorded resolved, also for an agent that declares them among its
    `**options` (`exploit_lastmile`: the module's default when not given); None without them."""
    from xgx.eval.objectnav import EvalConfig, run_facts
    from xgx.exploit.module import DEFAULT_EXPLOIT_RULES

    def rules(agent: str, **options: str) -> object:
        return run_facts(EvalConfig(agent=agent), options, small_dataset)["exploit_rules"]

    assert rules("exploit_lastmile") == DEFAULT_EXPLOIT_RULES == "clear_line"
    assert rules("exploit_lastmile", exploit_rules="paper") == "paper"
    assert rules("exploit_lastmile_learned") == DEFAULT_EXPLOIT_RULES
    assert rules("frontier") == DEFAULT_EXPLOIT_RULES
    assert rules("shortest_path") is None
