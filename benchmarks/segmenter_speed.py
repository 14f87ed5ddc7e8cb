"""Per-frame inference time of the segmenter networks at 128x128 on one core (issue 18 item 1).

`LearnedSegmenter.predict` (tensors in, network, softmax, labels out: what an agent calls each
step) with one torch thread, on random 128x128 frames (a convolution network's time does not
depend on the pixels or the weights), for the first segmenter's network (residual-block stem,
widths 16-32-64-96) and the recipe's (configs/segmenter_agent_views.yaml: widths 8-16-32-96,
a one-convolution stem and one convolution per depth stage), each run by every runtime of
`xgx.perception.segmenter.RUNTIMES`: `eager` (the network's modules called from Python),
`torchscript` (a frozen TorchScript trace: the same numbers bit for bit) and `onnxruntime` (the
network exported to ONNX and run by ONNX Runtime on one thread, what
`LearnedSegmenter.from_checkpoint` runs on CPU by default: logits within float rounding), and
the shipped segmenter itself (`SEG`, loaded as every agent loads it: calibrated, `onnxruntime`;
and again with `segmenter_runtime=torchscript`, the default before). Rounds of `--round` runs alternate between them all, so
a change of the machine's load hits all alike. Wall and CPU times
(`xgx.eval.segmenter.predict_times`); the median CPU time, what a frame costs one core whatever
else runs, is held against the 5 ms budget.

    .venv/bin/python benchmarks/segmenter_speed.py --out results/objectnav/segmenter_speed.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path
from typing import Any

import numpy as np
import torch

from xgx.eval.segmenter import predict_times, timing_summary
from xgx.perception.model import ModelConfig, RedNetLite, num_parameters
from xgx.perception.segmenter import RUNTIMES, LearnedSegmenter
from xgx.train.segmenter import TrainConfig
from xgx.utils.config import load_yaml

RECIPE = Path(__file__).parents[1] / "configs" / "segmenter_agent_views.yaml"
SEG = "results/objectnav/segmenter_rednet_lite_128.pt"


def onnxruntime_version() -> str | None:
    try:
        import onnxruntime
    except ImportError:
        return None
    return str(onnxruntime.__version__)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=300, help="timed runs per network")
    p.add_argument("--round", type=int, default=50, help="runs per network before switching")
    p.add_argument("--budget-ms", type=float, default=5.0)
    p.add_argument("--out", default=None, help="JSON file (default: print only)")
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    nets = {
        "first (block stem, 16-32-64-96)": ModelConfig(),
        "recipe (conv stem and depth stages, 8-16-32-96)": load_yaml(TrainConfig, RECIPE).model,
    }
    segmenters = {
        f"{k}, {runtime}": LearnedSegmenter(RedNetLite(c), (128, 128), runtime=runtime)
        for k, c in nets.items()
        for runtime in RUNTIMES
    }
    segmenters[f"shipped ({SEG}), as agents load it"] = LearnedSegmenter.from_checkpoint(SEG)
    segmenters[f"shipped ({SEG}), torchscript"] = LearnedSegmenter.from_checkpoint(
        SEG, runtime="torchscript"
    )
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (16, 128, 128, 3), dtype=np.uint8)
    depth = rng.uniform(0.3, 6.0, (16, 128, 128)).astype(np.float32)
    times: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {k: [] for k in segmenters}
    before = os.getloadavg()
    for _ in range(-(-args.runs // args.round)):
        for name, seg in segmenters.items():
            times[name].append(predict_times(seg, rgb, depth, args.round, warmup=5))
    out: dict[str, Any] = {
        "command": "benchmarks/segmenter.sh speed",
        "frame": "128x128",
        "cpu": platform.processor() or platform.machine(),
        "torch": torch.__version__,
        "onnxruntime": onnxruntime_version(),
        "load_average_before": [round(v, 2) for v in before],
        "load_average_after": [round(v, 2) for v in os.getloadavg()],
        "networks": {},
    }
    for name, seg in segmenters.items():
        wall, cpu = (np.concatenate([t[k] for t in times[name]])[: args.runs] for k in (0, 1))
        summary = timing_summary(wall, cpu, args.budget_ms)
        out["networks"][name] = {
            "model": {**vars(seg.model.cfg), "widths": list(seg.model.cfg.widths)},
            "runtime": seg.runtime,
            "parameters": num_parameters(seg.model),
            **summary,
        }
        print(
            f"{name}: median CPU time {summary['cpu_median_ms']:.2f} ms, "
            f"wall {summary['median_ms']:.2f} ms"
        )
    print(f"load average {out['load_average_before']} -> {out['load_average_after']}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
