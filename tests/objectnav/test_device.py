"""`--device auto|cpu|cuda` of xgx train, il, minigrid, eval and segmenter train / eval: cpu and
auto run (auto is the CPU without a GPU) and agree, cuda without a GPU is a one-line error before
anything is written, and checkpoints hold CPU tensors. The tests marked `cuda` (skipped without a
GPU; on a GPU machine `pytest -m cuda`) train and evaluate tiny runs on the GPU."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from xgx.agents.policy_agent import load_policy
from xgx.cli import main as cli_main
from xgx.utils.checkpoint import on_cpu
from xgx.utils.device import resolve_device

HAS_CUDA = torch.cuda.is_available()
needs_cuda = pytest.mark.skipif(not HAS_CUDA, reason="needs a CUDA GPU")
EMPTY5 = "MiniGrid-Empty-5x5-v0"


def train_args(dataset: str, run: Path, *extra: str) -> list[str]:
    return [
        "train",
        "--camera", "32x32",
        "--dataset", dataset,
        "--num-envs", "2",
        "--vector", "sync",
        "--rollout-steps", "4",
        "--total-frames", "16",
        "--run-dir", str(run),
        "--critic-warmup-updates", "1",
        "--actor-ramp-updates", "1",
        "--ppo.num-minibatches", "1",
        "--max-episode-steps", "6",
        "--no-progress",
        *extra,
    ]  # fmt: skip


def eval_args(dataset: str, checkpoint: Path, out: Path, *extra: str) -> list[str]:
    return [
        "eval",
        "--agent", "policy",
        "--agent-option", f"checkpoint={checkpoint}", "exploit=true",
        "--dataset", dataset,
        "--episodes", "2",
        "--camera", "32x32",
        "--out-dir", str(out),
        "--no-progress",
        *extra,
    ]  # fmt: skip


def minigrid_args(out: Path, *extra: str) -> list[str]:
    return [
        "minigrid", "--env", EMPTY5, "--algo", "xgx", "--seeds", "0", "--frames", "256",
        "--out-dir", str(out), "--run.num-envs", "4", "--run.num-steps", "32",
        "--run.eval-episodes", "2", "--run.no-tensorboard", *extra,
    ]  # fmt: skip


def all_on_cpu(obj: Any) -> bool:
    if isinstance(obj, torch.Tensor):
        return obj.device.type == "cpu"
    if isinstance(obj, dict):
        return all(all_on_cpu(v) for v in obj.values())
    if isinstance(obj, list | tuple):
        return all(all_on_cpu(v) for v in obj)
    return True


def records(out: Path) -> list[dict[str, Any]]:
    keep = ("episode", "success", "spl", "num_steps", "distance_to_goal", "collisions")
    lines = (out / "episodes.jsonl").read_text().splitlines()
    return [{k: json.loads(line).get(k) for k in keep} for line in lines]


def test_resolve_device(monkeypatch: pytest.MonkeyPatch) -> None:
    assert resolve_device("cpu") == torch.device("cpu")
    with pytest.raises(ValueError, match="use auto, cpu or cuda"):
        resolve_device("gpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == torch.device("cpu")
    with pytest.raises(ValueError, match="sees no CUDA GPU"):
        resolve_device("cuda")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    monkeypatch.setenv("LOCAL_RANK", "3")  # torchrun's process 3 of a node with 2 GPUs
    assert resolve_device("auto") == resolve_device("cuda") == torch.device("cuda", 1)


def test_checkpoints_keep_cpu_objects_as_they_are() -> None:
    state = {"model": torch.nn.GRU(3, 4).state_dict(), "rng": (1, [torch.zeros(2)]), "n": 3}
    assert on_cpu(state) is state  # nothing copied on a CPU run
    assert hasattr(on_cpu(state)["model"], "_metadata")


@pytest.mark.skipif(HAS_CUDA, reason="checks the refusal on a machine without a GPU")
@pytest.mark.parametrize(
    "command", ["train", "il", "minigrid", "eval", "segmenter train", "segmenter eval"]
)
def test_cuda_without_a_gpu_is_refused_in_one_line_before_anything_is_written(
    command: str, small_dataset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    args = {
        "train": train_args(small_dataset, out),
        "il": ["il", "--demos", str(tmp_path / "demos"), "--run-dir", str(out), "--no-progress"],
        "minigrid": minigrid_args(out),
        "eval": eval_args(small_dataset, tmp_path / "missing.pt", out),
        "segmenter train": ["segmenter", "train", "--run-dir", str(out), "--no-progress"],
        "segmenter eval": [
            "segmenter",
            "eval",
            "--checkpoint",
            str(tmp_path / "missing.pt"),
            "--out",
            str(out / "segmenter.json"),
            "--no-progress",
        ],
    }[command]
    assert cli_main([*args, "--device", "cuda"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"xgx {command}: --device cuda: ")
    assert "sees no CUDA GPU" in err and "Traceback" not in err
    assert not out.exists()


def test_train_and_eval_with_cpu_and_auto_agree(small_dataset: str, tmp_path: Path) -> None:
    """Without a GPU `auto` is the CPU: the same parameters, the same evaluated episodes."""
    runs = {}
    for device in ("cpu", "auto"):
        run = tmp_path / f"train_{device}"
        assert cli_main(train_args(small_dataset, run, "--device", device)) == 0
        state = torch.load(run / "latest.pt", weights_only=False)
        assert all_on_cpu(state["model"]) and all_on_cpu(state["optimizer"])
        summary = json.loads((run / "summary.json").read_text())
        assert summary["device"] == ("cpu" if device == "cpu" or not HAS_CUDA else "cuda:0")
        runs[device] = state
        out = tmp_path / f"eval_{device}"
        assert cli_main(eval_args(small_dataset, run / "latest.pt", out, "--device", device)) == 0
        facts = json.loads((out / "summary.json").read_text())
        assert facts["agent_options"]["device"] == resolve_device(device).type
    if not HAS_CUDA:
        for key, value in runs["cpu"]["model"].items():
            assert torch.equal(runs["auto"]["model"][key], value), key
        assert records(tmp_path / "eval_cpu") == records(tmp_path / "eval_auto")


def test_minigrid_with_cpu_and_auto_agree(tmp_path: Path) -> None:
    curves = []
    for device in ("cpu", "auto"):
        out = tmp_path / device
        assert cli_main(minigrid_args(out, "--device", device)) == 0
        state = torch.load(out / f"{EMPTY5}__xgx__0" / "latest.pt", weights_only=False)
        assert all_on_cpu(state["model"]) and all_on_cpu(state["optimizer"])
        curves.append([{k: v for k, v in r.items() if k != "steps_per_s"} for r in state["curve"]])
    if not HAS_CUDA:
        assert json.dumps(curves[0]) == json.dumps(curves[1])


# ------------------------------------------------------------------ on a GPU (pytest -m cuda)


@pytest.mark.cuda
@needs_cuda
@pytest.mark.timeout(300)
@pytest.mark.parametrize("mode", ["xgx", "ppo"])
def test_tiny_train_and_eval_on_cuda(small_dataset: str, tmp_path: Path, mode: str) -> None:
    run = tmp_path / "run"
    assert cli_main(train_args(small_dataset, run, "--mode", mode, "--device", "cuda")) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["device"].startswith("cuda") and summary["frames"] == 16
    state = torch.load(run / "latest.pt", weights_only=False)
    assert all_on_cpu(state)  # device-independent: model, optimiser, RNG
    assert all(np.isfinite(r["value_loss"]) for r in state["curve"])
    # resumed on the GPU, and the checkpoint loads on the CPU
    more = train_args(small_dataset, run, "--mode", mode, "--device", "cuda", "--resume")
    assert cli_main([*more, "--total-frames", "24"]) == 0
    policy, _ = load_policy(run / "latest.pt", "cpu")
    assert policy.device.type == "cpu"
    out = tmp_path / "eval"
    assert cli_main(eval_args(small_dataset, run / "latest.pt", out, "--device", "cuda")) == 0
    facts = json.loads((out / "summary.json").read_text())
    assert facts["agent_options"]["device"] == "cuda" and len(records(out)) == 2


@pytest.mark.cuda
@needs_cuda
@pytest.mark.timeout(300)
def test_minigrid_on_cuda_and_the_loop_against_the_cpu(tmp_path: Path) -> None:
    assert cli_main(minigrid_args(tmp_path / "mg", "--device", "cuda")) == 0
    state = torch.load(tmp_path / "mg" / f"{EMPTY5}__xgx__0" / "latest.pt", weights_only=False)
    assert all_on_cpu(state) and state["frames"] == 256
    # the shared loop and PPO on the GPU follow the CPU's to float tolerance
    from xgx.algo.ppo import ppo_update
    from xgx.algo.rollout import Collector
    from xgx.envs.minigrid import make_vector_env
    from xgx.train.minigrid import RunConfig, build_policy, planner_proposals

    cfg = RunConfig(env=EMPTY5, hidden_size=16)
    stats = []
    for device in ("cpu", "cuda"):
        envs = make_vector_env(EMPTY5, 4)
        obs, _ = envs.reset(seed=[0, 1, 2, 3])
        torch.manual_seed(0)
        policy = build_policy(cfg, 3).to(device)
        collector = Collector.start(envs, obs, policy, 16, teacher=planner_proposals)
        gens = [torch.Generator().manual_seed(i) for i in range(4)]
        collector.collect(16, gens)
        batch = collector.finish(16)
        assert batch.actions.device.type == device and batch.teacher.any()
        optimizer = torch.optim.Adam(policy.parameters(), lr=1e-3)
        stats.append(
            ppo_update(policy, optimizer, batch, cfg.ppo, torch.Generator().manual_seed(0))
        )
        envs.close()
    for key in ("policy_loss", "value_loss", "entropy", "grad_norm", "teacher_fraction"):
        assert stats[1][key] == pytest.approx(stats[0][key], rel=1e-4, abs=1e-6), key
