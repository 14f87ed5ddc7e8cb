"""DD-PPO across nodes: two `torchrun --nnodes 2` launches on this machine (node ranks 0 and 1,
c10d rendezvous on localhost, one run folder on "shared storage") train exactly the parameters
of one `torchrun --nproc_per_node 2` launch. Tiny runs: 32x32 camera, 3 updates."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from test_train_rl import ROOT, run_xgx, tiny_args

from xgx.bench.train import free_port


def node_command(node_rank: int, port: int, args: list[str]) -> list[str]:
    """What a user types on node `node_rank` of 2 (docs/training.md, Scale-out)."""
    torchrun = str(Path(sys.executable).with_name("torchrun"))
    return [
        torchrun,
        "--nnodes", "2",
        "--nproc_per_node", "1",
        "--node_rank", str(node_rank),
        "--rdzv_backend", "c10d",
        "--rdzv_endpoint", f"127.0.0.1:{port}",
        "--rdzv_id", "xgx-two-nodes",
        "-m", "xgx.cli", "train", *args,
    ]  # fmt: skip


@pytest.mark.timeout(300)
def test_two_nodes_train_what_one_node_with_two_processes_trains(
    small_dataset: str, tmp_path: Path
) -> None:
    rules = ["--exploit-rules", "paper"]
    args = tiny_args(small_dataset, tmp_path / "nodes", num_envs=1) + rules
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    port = free_port()
    nodes = [
        subprocess.Popen(
            node_command(rank, port, args),
            env=env,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for rank in (0, 1)
    ]
    outputs = [node.communicate(timeout=240) for node in nodes]
    for node, (_, err) in zip(nodes, outputs, strict=True):
        assert node.returncode == 0, err[-3000:]
    one = run_xgx(tiny_args(small_dataset, tmp_path / "one", num_envs=1) + rules, nproc=2)
    assert one.returncode == 0, one.stderr[-2000:]
    for rank in (0, 1):  # the parameters after every update, on every process
        two_nodes = json.loads((tmp_path / "nodes" / f"digests_rank{rank}.json").read_text())
        one_node = json.loads((tmp_path / "one" / f"digests_rank{rank}.json").read_text())
        assert len(two_nodes) == 3 and two_nodes == one_node
    a = torch.load(tmp_path / "one" / "latest.pt", weights_only=False)
    b = torch.load(tmp_path / "nodes" / "latest.pt", weights_only=False)
    assert a["model"].keys() == b["model"].keys()
    for key, value in a["model"].items():
        assert torch.equal(b["model"][key], value), key
    assert a["progress"]["frames"] == b["progress"]["frames"] == 48
