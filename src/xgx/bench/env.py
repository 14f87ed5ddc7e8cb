"""`xgx bench env`: ObjectNav throughput, environment steps against raw rendering.

Figures (all with RGB + depth + semantic at the chosen resolution):
- `steps_per_s`: `env.step` with random non-STOP actions (episodes truncate at 500 steps and
  reset, counted in the time), one process.
- `render_steps_per_s`: `HouseRenderer.render` alone at the same poses; env steps and renders
  alternate in blocks of 250 so that a change of load hits both alike.
- `env_overhead`: render_steps_per_s / steps_per_s - 1 (the cost of the task on top of drawing).
- `*_per_cpu_s`: the same per CPU second of the process (llvmpipe threads included), a figure
  that other work on the machine disturbs much less than wall-clock rates.
- with `--processes N`: N processes step their own env at once; `steps_per_s` is their sum,
  `speedup` the ratio to one process measured in the same run.
- `house_build_s`: house generation + navigation grid + MuJoCo scene compile and upload, per
  house (mean and max over `--houses` houses).
The machine's load average is recorded beside the numbers: other work on the cores skews them.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import tyro

ACTION_PROBS = np.array([0.0, 0.5, 0.2, 0.2, 0.05, 0.05])


@dataclass
class BenchConfig:
    """Measure ObjectNav env and renderer throughput."""

    resolution: str = "128"
    """camera preset (128, 256, paper = 640x480, or WxH)"""
    steps: int = 2000
    """timed steps per measurement"""
    processes: int = 1
    """also measure this many processes stepping at once (1 = single process only)"""
    houses: int = 10
    """houses timed for generation + scene build"""
    all: bool = False
    """the full matrix: 128, 256 and 640x480 in one process, 128 in 2 processes, house build"""
    json: bool = False
    """print the result as JSON"""
    out: str | None = None
    """also write the JSON to this file"""


def _env(resolution: str) -> Any:
    from xgx.envs.objectnav.env import ObjectNavEnv

    return ObjectNavEnv(split="val", camera=resolution, compute_coverage=False)


def paired_steps_per_s(
    resolution: str, steps: int, seed: int = 0, block: int = 250
) -> dict[str, float]:
    """Env steps and raw renders of the same poses, in alternating blocks (fair under load).

    Returns steps per wall-clock second and per CPU second of this process for both.
    """
    env = _env(resolution)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(20):  # warm-up: first frames pay for shader compilation and caches
        env.step(1 + int(rng.integers(5)))
    renderer = env.renderer
    wall = {"env": 0.0, "render": 0.0}
    cpu = {"env": 0.0, "render": 0.0}
    done = 0
    while done < steps:
        n = min(block, steps - done)
        poses = []
        t0, c0 = time.perf_counter(), time.process_time()
        for a in rng.choice(6, size=n, p=ACTION_PROBS):
            _, _, terminated, truncated, _ = env.step(int(a))
            poses.append(env.pose)
            if terminated or truncated:
                env.reset()
        wall["env"] += time.perf_counter() - t0
        cpu["env"] += time.process_time() - c0
        t0, c0 = time.perf_counter(), time.process_time()
        for p in poses:
            renderer.render(p.x_m, p.y_m, p.yaw_rad, p.tilt_rad)
        wall["render"] += time.perf_counter() - t0
        cpu["render"] += time.process_time() - c0
        done += n
    env.close()
    return {
        "steps_per_s": steps / wall["env"],
        "render_steps_per_s": steps / wall["render"],
        "steps_per_cpu_s": steps / cpu["env"],
        "render_steps_per_cpu_s": steps / cpu["render"],
    }


def _worker(args: tuple[str, int, int, Any]) -> float:
    from xgx.task.camera import camera_preset

    resolution, steps, seed, barrier = args
    cam = camera_preset(resolution)
    # one rasteriser per process (DESIGN section 3); small frames draw fastest without threads
    os.environ.setdefault("LP_NUM_THREADS", "0" if cam.width * cam.height <= 256 * 256 else "1")
    env = _env(resolution)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(20):
        env.step(1 + int(rng.integers(5)))
    barrier.wait()
    t0 = time.perf_counter()
    for a in rng.choice(6, size=steps, p=ACTION_PROBS):
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def multi_process_steps_per_s(resolution: str, steps: int, processes: int) -> list[float]:
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager:
        barrier = manager.Barrier(processes)
        with ctx.Pool(processes) as pool:
            return pool.map(_worker, [(resolution, steps, k, barrier) for k in range(processes)])


def house_build_s(houses: int) -> dict[str, float]:
    from xgx.envs.objectnav.dataset import SPLIT_SEEDS
    from xgx.envs.objectnav.house import generate_house
    from xgx.envs.objectnav.render import HouseRenderer
    from xgx.envs.objectnav.scene import build_scene
    from xgx.task.camera import camera_preset

    renderer = HouseRenderer(camera_preset("128"))
    gen, grid, scene = [], [], []
    for k in range(houses):
        t0 = time.perf_counter()
        house = generate_house(SPLIT_SEEDS["val"] + 500 + k)
        t1 = time.perf_counter()
        built = build_scene(house)
        t2 = time.perf_counter()
        renderer.set_house(built.house)
        t3 = time.perf_counter()
        gen.append(t1 - t0)
        grid.append(t2 - t1)
        scene.append(t3 - t2)
    renderer.close()
    total = np.array(gen) + np.array(grid) + np.array(scene)
    return {
        "generate_mean": float(np.mean(gen)),
        "nav_grid_mean": float(np.mean(grid)),
        "mujoco_scene_mean": float(np.mean(scene)),
        "total_mean": float(total.mean()),
        "total_max": float(total.max()),
    }


def measure(resolution: str, steps: int, processes: int) -> dict[str, Any]:
    rates = paired_steps_per_s(resolution, steps)
    env_rate = rates["steps_per_s"]
    out: dict[str, Any] = {"resolution": resolution, "steps": steps, **rates}
    out["env_overhead"] = rates["render_steps_per_s"] / env_rate - 1.0
    out["env_overhead_cpu"] = rates["render_steps_per_cpu_s"] / rates["steps_per_cpu_s"] - 1.0
    if processes > 1:
        per_process = multi_process_steps_per_s(resolution, steps, processes)
        out["processes"] = processes
        out["multi_process_steps_per_s"] = float(sum(per_process))
        out["per_process_steps_per_s"] = per_process
        out["speedup"] = float(sum(per_process) / env_rate)
    return out


def main(argv: list[str]) -> int:
    cfg = tyro.cli(BenchConfig, args=argv)
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    if cfg.all:
        runs = [
            measure("128", cfg.steps, 2),
            measure("256", cfg.steps, 1),
            measure("paper", cfg.steps, 1),
        ]
        result: dict[str, Any] = dict(runs[0])
        result["runs"] = runs
    else:
        result = measure(cfg.resolution, cfg.steps, cfg.processes)
    result["house_build_s"] = house_build_s(cfg.houses)
    result.update(
        {
            "load_average_before": list(load_before),
            "load_average_after": list(os.getloadavg()),
            "cpu_count": os.cpu_count(),
            "seconds": time.perf_counter() - t0,
            "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
            # other processes were using the cores: rates (above all `speedup`) are lower bounds
            "busy": max(load_before[0], os.getloadavg()[0]) > 0.5 * (os.cpu_count() or 1),
            "command": "xgx bench env " + " ".join(argv),
        }
    )
    text = json.dumps(result, indent=None if cfg.json else 2)
    if cfg.out:
        with open(cfg.out, "w") as f:
            f.write(json.dumps(result, indent=2) + "\n")
    sys.stdout.write(text + "\n")
    return 0
