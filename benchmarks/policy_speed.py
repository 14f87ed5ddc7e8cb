"""Per-step inference time of the shipped explorer policy on one core, eager against ONNX Runtime.

`PolicyStep` (`xgx.policy.runtime`) on one environment's observation (batch 1, what `xgx eval`,
the Navigator and `xgx serve` call every step) and on a batch of 4 (a trainer's rollout of 4
environments), at the benchmark's 128x128 camera and the robot's 640x480 (the policy resizes
either to its 64x64 input), with one torch thread and glibc's thresholds as every `xgx` command sets them
(`xgx.utils.memory`). Rounds of `--round` calls alternate between
the runtimes, so a change of the machine's load hits both alike. Wall and CPU (calling thread)
times in ms; ONNX Runtime runs on the calling thread too (one intra-op thread), so its CPU time
is what a step costs one core. `prepare only` times the encoder's weight-free input
preparation (the resize to 64x64, eager under both runtimes: at 640x480 most of a step). Also
the largest difference of the logits and of the hidden
state between the two, and the one-off export cost.

    .venv/bin/python benchmarks/policy_speed.py --out results/objectnav/policy_runtime/speed.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from xgx.agents.policy_agent import load_policy
from xgx.policy.runtime import POLICY_RUNTIMES, PolicyStep
from xgx.utils.hashing import file_sha256
from xgx.utils.memory import keep_large_allocations

CHECKPOINT = "results/objectnav/xgx_cpu.pt"
SHAPES = {"128x128, batch 1": (1, 128, 128), "640x480, batch 1": (1, 480, 640)}
SHAPES["128x128, batch 4"] = (4, 128, 128)


def inputs(batch: int, h: int, w: int) -> tuple[dict[str, torch.Tensor], ...]:
    g = torch.Generator().manual_seed(0)
    obs = {
        "rgb": torch.randint(0, 256, (batch, h, w, 3), dtype=torch.uint8, generator=g),
        "depth": torch.rand(batch, h, w, 1, generator=g) * 5.0,
        "objectgoal": torch.randint(0, 6, (batch, 1), generator=g),
        "gps": torch.randn(batch, 2, generator=g),
        "compass": torch.randn(batch, 1, generator=g),
    }
    return (obs,)


def times(step: Any, args: tuple[Any, ...], runs: int) -> tuple[list[float], list[float]]:
    wall, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.thread_time()
        with torch.no_grad():
            step(*args)
        cpu.append(1e3 * (time.thread_time() - c0))
        wall.append(1e3 * (time.perf_counter() - t0))
    return wall, cpu


def summary(wall: list[float], cpu: list[float]) -> dict[str, float]:
    w, c = np.asarray(wall), np.asarray(cpu)
    return {
        "runs": len(w),
        "median_ms": float(np.median(w)),
        "p90_ms": float(np.percentile(w, 90)),
        "cpu_median_ms": float(np.median(c)),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", default=CHECKPOINT)
    p.add_argument("--runs", type=int, default=400, help="timed calls per runtime and shape")
    p.add_argument("--round", type=int, default=50, help="calls per runtime before switching")
    p.add_argument("--out", default=None, help="JSON file (default: print only)")
    args = p.parse_args()
    torch.set_num_threads(1)
    malloc = keep_large_allocations()  # as every `xgx` command runs (xgx.utils.memory)
    policy, cfg = load_policy(args.checkpoint)
    before = os.getloadavg()
    rows: dict[str, Any] = {}
    for name, (batch, h, w) in SHAPES.items():
        (obs,) = inputs(batch, h, w)
        g = torch.Generator().manual_seed(1)
        hidden = torch.randn(batch, policy.num_layers, policy.hidden_size, generator=g)
        start = torch.zeros(batch, dtype=torch.bool)
        prev = torch.ones(batch, dtype=torch.long)
        call = (obs, hidden, start, prev)
        steps: dict[str, Any] = {r: PolicyStep(policy, r) for r in POLICY_RUNTIMES}
        t0 = time.perf_counter()
        with torch.no_grad():
            outs = {r: s(*call) for r, s in steps.items()}  # the first call exports
        first_call_s = time.perf_counter() - t0
        eager, onnx = outs["eager"], outs["onnxruntime"]
        finite = torch.isfinite(eager[0])
        # the encoder's weight-free preparation (resize to 64x64), eager under both runtimes
        steps["prepare only"] = lambda o, *_: policy.prepare(o)
        acc: dict[str, tuple[list[float], list[float]]] = {r: ([], []) for r in steps}
        for s in steps.values():  # warm up
            times(s, call, 20)
        for _ in range(-(-args.runs // args.round)):
            for r, s in steps.items():
                wall, cpu = times(s, call, args.round)
                acc[r][0].extend(wall)
                acc[r][1].extend(cpu)
        row: dict[str, Any] = {r: summary(*acc[r]) for r in steps}
        row["speedup_cpu_median"] = (
            row["eager"]["cpu_median_ms"] / row["onnxruntime"]["cpu_median_ms"]
        )
        row["max_abs_diff"] = {
            "logits": float((eager[0][finite] - onnx[0][finite]).abs().max()),
            "values": float((eager[1] - onnx[1]).abs().max()),
            "hidden": float((eager[2] - onnx[2]).abs().max()),
        }
        row["same_forbidden_logits"] = bool(torch.equal(finite, torch.isfinite(onnx[0])))
        row["first_calls_seconds_incl_export"] = first_call_s
        rows[name] = row
    out = {
        "benchmark": "benchmarks/policy_speed.py",
        "command": "benchmarks/policy_runtime.sh speed",
        "checkpoint": args.checkpoint,
        "checkpoint_sha256": file_sha256(args.checkpoint),
        "policy_config": {"arch": cfg.arch, "image_hw": list(cfg.image_hw)},
        "torch": torch.__version__,
        "onnxruntime": __import__("onnxruntime").__version__,
        "torch_threads": torch.get_num_threads(),
        "keep_large_allocations": malloc,
        "machine": {"cpu": platform.machine(), "cores": os.cpu_count()},
        "load_average_before": [round(x, 2) for x in before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
        "rows": rows,
    }
    text = json.dumps(out, indent=1)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
