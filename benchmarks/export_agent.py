"""Export the shipped XGX agent, results/objectnav/xgx_cpu.pt, from the run that trained it.

The run is the best XGX fine-tuning measured so far (issue 21): row (c) of the scaled runs,
seed 0, `benchmarks/stop_owner.sh scale xgx_exploit_behaviour_s0 MINUTES` (`xgx train`'s default
recipe, 1.536M frames; its checkpoint is committed,
results/objectnav/stop_owner/scale/xgx_exploit_behaviour_s0/latest.pt); `make demo` loads the
export. The first shipped agent (benchmarks/finetune.sh's run, the paper's STOP ownership) is
kept beside it (results/archive.yaml). The export is `xgx.agents.policy_agent.export_policy`: the trainer's checkpoint
without its optimiser state and training curve (what `load_policy` needs, plus the training
config and progress), with `exported_from` (the path as given here) and its sha256, and
`inference` (`INFERENCE`): the hand-over distance chosen on val for running it
(`benchmarks/inference.sh choices`, results/objectnav/inference/), which `--agent policy` runs
where no `delta_m` option is given.

    .venv/bin/python benchmarks/export_agent.py           # the run's latest.pt -> results/objectnav/xgx_cpu.pt
    .venv/bin/python benchmarks/export_agent.py --check   # is the committed file that run's export?

Prints JSON: the file written (or checked), its keys, where it came from, and any problems.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import torch

from xgx.agents.policy_agent import export_policy
from xgx.utils.checkpoint import read_checkpoint

RUN_CHECKPOINT = "results/objectnav/stop_owner/scale/xgx_exploit_behaviour_s0/latest.pt"
SHIPPED = "results/objectnav/xgx_cpu.pt"
INFERENCE = {
    "handover": "frontier",
    "delta_m": 7.0,
    "chosen_on": {
        "split": "val",
        "dataset": "data/objectnav/val_g6_100x4.json.gz",
        "episodes": 400,
        "command": "benchmarks/inference.sh choices",
        "table": "results/objectnav/inference/table.json",
    },
}
"""how the export is run by default: the frontier hand-over at goal range <= 7 m instead of
the preset's 5 m (val SPL +0.020 [0.009, 0.032] paired, success unchanged)"""


def export(checkpoint: str, out: str) -> dict[str, Any]:
    """Write the export of `checkpoint` to `out`; what it holds."""
    export_policy(checkpoint, out, inference=INFERENCE)
    state = read_checkpoint(Path(out))
    return {
        "out": out,
        "keys": list(state),
        "exported_from": state["exported_from"],
        "exported_from_sha256": state["exported_from_sha256"],
        "progress": state.get("progress"),
        "inference": state.get("inference"),
    }


def differences(checkpoint: str, shipped: str) -> list[str]:
    """How the export of `checkpoint` differs from the file `shipped` (empty: the same keys,
    source, sha256, configs, progress and weights)."""
    with tempfile.TemporaryDirectory() as tmp:
        fresh = read_checkpoint(Path(export(checkpoint, str(Path(tmp, "fresh.pt")))["out"]))
    old = read_checkpoint(Path(shipped))
    problems = []
    if list(fresh) != list(old):
        problems.append(f"keys {list(old)} != the export's {list(fresh)}")
    for key in sorted(set(fresh) & set(old) - {"model"}):
        if fresh[key] != old[key]:
            problems.append(f"{key}: {old[key]!r} != the export's {fresh[key]!r}")
    model, old_model = fresh.get("model", {}), old.get("model", {})
    if list(model) != list(old_model) or not all(
        torch.equal(model[k], old_model[k]) for k in model
    ):
        problems.append("model weights differ")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--checkpoint", default=RUN_CHECKPOINT)
    parser.add_argument("--out", default=SHIPPED)
    parser.add_argument(
        "--check", action="store_true", help="compare the export with --out, write nothing"
    )
    args = parser.parse_args(argv)
    if not Path(args.checkpoint).exists():
        sys.stderr.write(
            f"{args.checkpoint} does not exist: train it first "
            "(benchmarks/stop_owner.sh scale xgx_exploit_behaviour_s0 MINUTES, until finished)\n"
        )
        return 2
    if args.check:
        problems = differences(args.checkpoint, args.out)
        print(
            json.dumps({"checked": args.out, "checkpoint": args.checkpoint, "problems": problems})
        )
        return 1 if problems else 0
    print(json.dumps(export(args.checkpoint, args.out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
