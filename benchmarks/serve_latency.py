"""Per-step latency of `xgx serve` at 640x480 on one core (issue 19: median <= 30 ms), JSON out.

Starts `xgx serve` with the shipped agent (torch threads 1, pinned to `--server-cpu` with
`taskset` where it exists) once per mode: `gt` (the client sends the simulator's semantic
labels) and `segmenter` (the server runs the learned segmenter on every frame). This process is
the robot: it renders val episodes at the server's resolution (pinned to another core where
there is one), sends each frame through `xgx.runtime.client`, executes the reply's action, and
times each step from request to reply (`round_trip_ms`: what the robot waits, msgpack and
ZeroMQ included) and inside the server (`server_ms`: the reply's `compute_s`). The first
`--warmup` steps of each mode are left out. Rendering is not timed. Each mode also lists the
episodes its steps covered (`episodes`: category, steps per phase, and the outcome of each that
ended within the timed steps).

    benchmarks/serve_latency.sh                      # the full measurement
    .venv/bin/python benchmarks/serve_latency.py --episodes 1 --steps 5 --out /tmp/l.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.runtime.client import NavigatorClient
from xgx.utils.hashing import file_sha256


def _ms(values: list[float]) -> dict[str, float | int]:
    ms = 1000 * np.asarray(values, np.float64)
    if ms.size == 0:
        return {"n": 0}
    stats = {"median": np.median(ms), "p90": np.percentile(ms, 90), "mean": ms.mean()}
    return {
        "n": int(ms.size),
        **{k: round(float(v), 2) for k, v in stats.items()},
        "max": round(float(ms.max()), 2),
    }


def start_server(
    args: argparse.Namespace, segmenter: str | None
) -> tuple[subprocess.Popen[str], str]:
    cmd = [sys.executable, "-m", "xgx.cli", "serve", "--checkpoint", args.checkpoint]
    cmd += ["--camera", args.camera, "--threads", "1", "--bind", "tcp://127.0.0.1:*"]
    if segmenter is not None:
        cmd += ["--segmenter", segmenter]
    cmd += shlex.split(args.server_args)
    if shutil.which("taskset") and (os.cpu_count() or 1) > 1:
        cmd = ["taskset", "-c", str(args.server_cpu), *cmd]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if not line.startswith("xgx serve: listening on "):
        proc.kill()
        raise SystemExit(f"xgx serve did not start: {line!r}")
    return proc, line.split()[-1]


def episode_record(
    env: ObjectNavEnv, index: int, steps: int, phases: Counter[str], info: dict[str, Any]
) -> dict[str, Any]:
    """Which episode the timed steps covered and how it went: `finished` False where the timed
    steps ran out first (no outcome then)."""
    assert env.episode is not None
    out: dict[str, Any] = {
        "episode_index": index,
        "object_category": env.episode.object_category,
        "steps": steps,
        "phase_steps": dict(sorted(phases.items())),
        "finished": "metrics" in info,
    }
    if "metrics" in info:
        m = info["metrics"]
        out.update(success=bool(m["success"]), spl=round(float(m["spl"]), 4))
        out["distance_to_goal_m"] = round(float(m["distance_to_goal"]), 3)
    return out


def run_mode(args: argparse.Namespace, env: ObjectNavEnv, mode: str) -> dict[str, Any]:
    proc, endpoint = start_server(args, args.segmenter if mode == "segmenter" else None)
    round_trip: list[float] = []
    server: list[float] = []
    phases: dict[str, list[float]] = {}
    steps = 0
    episodes: list[dict[str, Any]] = []
    try:
        with NavigatorClient(endpoint, timeout_s=120) as nav:
            for index in range(args.episodes):
                if steps >= args.steps:
                    break
                obs, _ = env.reset(options={"episode_index": index})
                assert env.episode is not None
                nav.reset(env.episode.object_category, episode_index=index)
                done, first, info = False, steps, {}
                episode_phases: Counter[str] = Counter()
                while not done and steps < args.steps:
                    p = env.pose
                    semantic = obs["semantic"] if mode == "gt" else None
                    start = time.perf_counter()
                    reply = nav.step(
                        obs["rgb"], obs["depth"], (p.x_m, p.y_m, p.yaw_rad), time.time(), semantic
                    )
                    elapsed = time.perf_counter() - start
                    steps += 1
                    if steps > args.warmup:
                        round_trip.append(elapsed)
                        server.append(reply["compute_s"])
                        phases.setdefault(reply["phase"], []).append(elapsed)
                    episode_phases[reply["phase"]] += 1
                    obs, _, terminated, truncated, info = env.step(reply["action"])
                    done = terminated or truncated
                episodes.append(episode_record(env, index, steps - first, episode_phases, info))
            nav.close_server()
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    return {
        "steps": steps,
        "episodes": episodes,
        "round_trip_ms": _ms(round_trip),
        "server_ms": _ms(server),
        "round_trip_ms_by_phase": {k: _ms(v) for k, v in sorted(phases.items())},
    }


def main() -> None:
    p = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    p.add_argument("--checkpoint", default="results/objectnav/xgx_cpu.pt")
    p.add_argument("--segmenter", default="results/objectnav/segmenter_rednet_lite_128.pt")
    p.add_argument("--modes", nargs="+", default=["gt", "segmenter"], choices=["gt", "segmenter"])
    p.add_argument("--dataset", default=None, help="episode file (default: the val split's)")
    p.add_argument("--camera", default="640x480")
    p.add_argument("--episodes", type=int, default=5, help="at most this many val episodes")
    p.add_argument("--steps", type=int, default=500, help="timed steps per mode, at most")
    p.add_argument("--warmup", type=int, default=5, help="first steps left out of the statistics")
    p.add_argument("--server-cpu", type=int, default=0, help="the core xgx serve is pinned to")
    p.add_argument(
        "--server-args",
        default="",
        help="more `xgx serve` options, one string (e.g. '--goal-erode-px None')",
    )
    p.add_argument("--out", default="results/objectnav/serve_latency.json")
    args = p.parse_args()
    if (os.cpu_count() or 1) > 1 and hasattr(os, "sched_setaffinity"):
        others = sorted(os.sched_getaffinity(0) - {args.server_cpu})
        if others:
            os.sched_setaffinity(0, {others[0]})  # the robot's side keeps off the server's core
    env = ObjectNavEnv(
        split="val", dataset_path=args.dataset, camera=args.camera, compute_coverage=False
    )
    load_before = os.getloadavg()
    modes = {mode: run_mode(args, env, mode) for mode in args.modes}
    env.close()
    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    out = {
        "command": "benchmarks/serve_latency.sh",
        "commit": commit,
        "camera": args.camera,
        "checkpoint": args.checkpoint,
        "checkpoint_sha256": file_sha256(args.checkpoint),
        "segmenter": args.segmenter if "segmenter" in args.modes else None,
        "server_args": args.server_args,
        "torch_threads": 1,
        "server_cpu": args.server_cpu if shutil.which("taskset") else None,
        "target_median_ms": 30,
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "load_average_before": [round(x, 2) for x in load_before],
            "load_average_after": [round(x, 2) for x in os.getloadavg()],
        },
        "modes": modes,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
