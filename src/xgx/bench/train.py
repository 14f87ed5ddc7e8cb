"""`xgx bench train`: steps/s of `xgx train` with 1, 2, ... processes (DD-PPO scaling).

For each process count K it launches a short `xgx train` run (through `torchrun` when K > 1) with
the same per-process settings and a fresh policy, and measures, from process 0's curve, the
environment steps of all processes per second of wall time over the updates after the first
`warmup_updates` (which pay for imports, spawning workers and building houses). Prints JSON:
one row per K with steps/s, rollout / learner seconds per update, the speed-up over K = 1, and
where process 0's time goes (its curve.csv, `xgx.train.rl`): `ms_per_env_step` by part of the
rollout (`sim`: ObjectNavEnv steps and resets, rendering included; `exploit`: the guided
wrapper's switch and exploit module; `vector`: the vector env's batching, in-process envs only;
`obs`: numpy -> torch, `policy.prepare`, storage; `policy`: inference and sampling; `teacher`;
`env`: the wall time of `envs.step`, i.e. sim + exploit + vector in one process; `other`: the
rest of the rollout loop), `learner_ms_per_sample` and `learner_seconds_per_epoch`; and the
1-minute load average before and after each K (the machine may be shared).
"""

from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import tyro
import yaml

from xgx.exploit.handover import HandoverPreset
from xgx.policy.objectnav_net import PolicyPreset
from xgx.utils.device import Device

ROLLOUT_PARTS = ("sim", "exploit", "vector", "obs", "policy", "teacher", "env")
"""the rollout parts `xgx train` writes as `{part}_seconds` to curve.csv"""


@dataclass
class BenchTrainConfig:
    """Throughput of `xgx train` with several process counts."""

    nproc: list[int] = field(default_factory=lambda: [1, 2])
    """process counts to measure"""
    mode: str = "xgx"
    num_envs: int = 4
    """environments per process"""
    vector: str = "sync"
    """sync: each process steps its envs itself (one core per process); async: subprocesses"""
    camera: str = "128"
    rollout_steps: int = 32
    updates: int = 6
    """measured updates"""
    warmup_updates: int = 2
    threads: int = 1
    """torch threads per process"""
    split: str = "train"
    preset: PolicyPreset = "cpu"
    """policy preset of the fresh policy (`paper`: ResNet-50, 256x256, GRU 2x2048: pair it with
    --camera 256)"""
    device: Device = "auto"
    """where the policy and the learner run (`xgx train --device`)"""
    handover: HandoverPreset | None = None
    """the exploit module's hand-over in xgx mode (`xgx train --handover`; none: its default,
    frontier since issue 21, whose larger map makes the exploit phase dearer than the paper's
    xgx, the default when the throughput work began)"""
    json: bool = True


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def xgx_command(args: list[str], nproc: int = 1) -> list[str]:
    """`python -m xgx.cli ARGS`, through `torchrun` (a free local port) when nproc > 1."""
    if nproc == 1:
        return [sys.executable, "-m", "xgx.cli", *args]
    torchrun = str(Path(sys.executable).with_name("torchrun"))
    return [torchrun, f"--nproc_per_node={nproc}", f"--master_port={free_port()}",
            "-m", "xgx.cli", *args]  # fmt: skip


def train_args(cfg: BenchTrainConfig, k: int, run_dir: Path) -> list[str]:
    """The `xgx train` arguments of the run with `k` processes."""
    frames = (cfg.updates + cfg.warmup_updates) * cfg.rollout_steps * cfg.num_envs * k
    args = [
        "train",
        "--mode", cfg.mode,
        "--num-envs", str(cfg.num_envs),
        "--vector", cfg.vector,
        "--camera", cfg.camera,
        "--rollout-steps", str(cfg.rollout_steps),
        "--total-frames", str(frames),
        "--split", cfg.split,
        "--threads", str(cfg.threads),
        "--preset", cfg.preset,
        "--device", cfg.device,
        "--sync-fraction", "1.0",
        "--ckpt-every", "1000000",
        "--run-dir", str(run_dir),
        "--no-progress",
    ]  # fmt: skip
    if cfg.handover is not None:
        args += ["--handover", cfg.handover]
    return args


def run_one(cfg: BenchTrainConfig, k: int, run_dir: Path) -> dict[str, Any]:
    args = train_args(cfg, k, run_dir)
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": str(cfg.threads)}
    load_before = os.getloadavg()[0]
    done = subprocess.run(xgx_command(args, k), env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"xgx train with {k} processes failed:\n{done.stderr[-3000:]}")
    with (run_dir / "curve.csv").open() as f:
        rows = list(csv.DictReader(f))[cfg.warmup_updates :]
    steps = cfg.rollout_steps * cfg.num_envs * k * len(rows)
    seconds = sum(float(r["rollout_seconds"]) + float(r["learner_seconds"]) for r in rows)

    def mean(key: str) -> float:
        return sum(float(r[key]) for r in rows) / len(rows)

    own_steps = cfg.rollout_steps * cfg.num_envs  # process 0's env steps per update
    parts = {p: mean(f"{p}_seconds") for p in ROLLOUT_PARTS}
    parts["other"] = mean("rollout_seconds") - sum(
        parts[p] for p in ROLLOUT_PARTS if p not in ("sim", "exploit", "vector")
    )
    epochs = int(yaml.safe_load((run_dir / "config.yaml").read_text())["ppo"]["epochs"])
    return {
        "nproc": k,
        "steps_per_s": steps / seconds,
        "measured_updates": len(rows),
        "rollout_seconds_per_update": mean("rollout_seconds"),
        "learner_seconds_per_update": mean("learner_seconds"),
        "env_seconds_per_update": mean("env_seconds"),
        "ms_per_env_step": {p: 1000 * v / own_steps for p, v in parts.items()},
        "learner_ms_per_sample": 1000 * mean("learner_seconds") / own_steps,
        "learner_seconds_per_epoch": mean("learner_seconds") / epochs,
        "load_avg_1m": [load_before, os.getloadavg()[0]],
    }


def main(argv: list[str]) -> int:
    cfg = tyro.cli(BenchTrainConfig, args=argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in cfg.nproc:
            rows.append(run_one(cfg, k, Path(tmp) / f"k{k}"))
    base = next((r["steps_per_s"] for r in rows if r["nproc"] == 1), None)
    for r in rows:
        r["speedup_vs_1"] = r["steps_per_s"] / base if base else None
    out = {
        "benchmark": "xgx bench train",
        "config": asdict(cfg),
        "cpu_count": os.cpu_count(),
        "rows": rows,
        "command": "xgx bench train " + " ".join(argv),
    }
    sys.stdout.write(json.dumps(out, indent=None if cfg.json else 2) + "\n")
    return 0
