"""Where the fine-tuned agents fail, from the traced evaluations of benchmarks/finetune.sh.

Usage: python benchmarks/finetune_analysis.py results/objectnav/finetune
For each evaluation (runs/eval/finetune_{name}/episodes.jsonl) prints and writes
`analysis.{md,json}`: the failure classes (`xgx.eval.failures`), how episodes ended (explorer
STOP, exploit-module STOP, step limit), and the explorer's mean probability of STOP on explore
steps (from the traces): the quantity that says whether fine-tuning taught the explorer to stop
more or less often.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from xgx.bench.benchmark.report import failure_table
from xgx.eval import failures
from xgx.task import MAX_STEPS

NAMES = (
    "il_alone",
    "il_exploit",
    "a_ppo",
    "b_ppo_exploit",
    "c_xgx",
    "il_exploit_nostop",
    "b_ppo_exploit_nostop",
    "c_xgx_nostop",
)


def analyse(records: list[dict[str, Any]]) -> dict[str, Any]:
    ends = {"explorer_stop": 0, "exploit_stop": 0, "step_limit": 0}
    p_stop: list[float] = []
    for r in records:
        if not r.get("called_stop", r["num_steps"] < MAX_STEPS):
            ends["step_limit"] += 1
        elif r.get("stopped_by") == "exploit":
            ends["exploit_stop"] += 1
        else:
            ends["explorer_stop"] += 1
        trace = r.get("trace")
        if trace and trace.get("probs"):
            for phase, probs in zip(trace["phase"], trace["probs"], strict=True):
                if phase == "explore":
                    p_stop.append(probs[0])
    n = len(records)
    return {
        "episodes": n,
        "success": sum(r["success"] for r in records) / max(n, 1),
        "ended_by": {k: v / max(n, 1) for k, v in ends.items()},
        "explore_p_stop": sum(p_stop) / len(p_stop) if p_stop else None,
        "explore_steps": len(p_stop),
        "mean_steps": sum(r["num_steps"] for r in records) / max(n, 1),
        "failures": failures.breakdown(records),
    }


def main(folder: str) -> None:
    out = Path(folder)
    records: dict[str, list[dict[str, Any]]] = {}
    for name in NAMES:
        path = Path("runs/eval") / f"finetune_{name}" / "episodes.jsonl"
        if path.exists():
            with path.open() as f:
                records[name] = [json.loads(line) for line in f]
    table = {name: analyse(r) for name, r in records.items()}
    lines = [
        "| run | success | ended by explorer STOP | by exploit STOP | by step limit "
        "| explorer P(STOP) on explore steps | mean steps |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, a in table.items():
        e = a["ended_by"]
        p = "-" if a["explore_p_stop"] is None else f"{a['explore_p_stop']:.4f}"
        lines.append(
            f"| {name} | {a['success']:.3f} | {e['explorer_stop']:.3f} | {e['exploit_stop']:.3f} "
            f"| {e['step_limit']:.3f} | {p} | {a['mean_steps']:.0f} |"
        )
    lines += ["", *failure_table(records)]
    (out / "analysis.md").write_text("\n".join(lines) + "\n")
    (out / "analysis.json").write_text(json.dumps(table, indent=2) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/objectnav/finetune")
