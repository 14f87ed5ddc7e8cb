"""`xgx bench trainer`: throughput of the whole PPO loop (collection + GAE + update) on MiniGrid.

Env steps per second = frames / wall time of `train_run`, with evaluation, checkpoints and
TensorBoard off, in one process. Prints JSON.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import tyro

from xgx.train.minigrid import Algo, RunConfig, train_run


@dataclass
class TrainerBench:
    """Measure the MiniGrid trainer's env steps/s."""

    env: str = "empty"
    """MiniGrid task (alias or id)."""
    algo: Algo = "ppo"
    """Algorithm to time."""
    frames: int = 100_000
    """Environment steps to run."""
    num_envs: int = 16
    """Parallel environments."""
    seed: int = 0
    """Seed."""
    json: bool = False
    """Print only the JSON line."""


def main(argv: list[str]) -> int:
    args = tyro.cli(TrainerBench, args=argv)
    cfg = RunConfig(
        env=args.env,
        algo=args.algo,
        seed=args.seed,
        frames=args.frames,
        num_envs=args.num_envs,
        eval_episodes=0,
        checkpoint_every=0,
        tensorboard=False,
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = train_run(cfg, Path(tmp))
        wall = time.perf_counter() - t0
    out = {
        "env_steps_per_s": round(result["train_steps_per_s"], 1),
        "frames": result["frames"],
        "wall_s": round(wall, 2),
        "env": args.env,
        "algo": args.algo,
        "num_envs": args.num_envs,
        "cpu_count": os.cpu_count(),
        "load_avg_1m": round(os.getloadavg()[0], 2),
        "python": platform.python_version(),
        "command": "xgx bench trainer " + " ".join(argv),
    }
    if not args.json:
        print(
            f"{out['env_steps_per_s']:.0f} env steps/s ({out['frames']} frames, {wall:.1f} s)",
            file=sys.stderr,
        )
    print(json.dumps(out))
    return 0
