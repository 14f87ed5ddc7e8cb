"""Issue 17: do the committed MiniGrid curves reproduce on the shared rollout loop? Compares each
re-run's curve.csv with results/minigrid/curves/{env}__{algo}__{seed}.csv: whether the rows before
the last update are identical (frames and training return), and the final returns of both.
Prints JSON.   python benchmarks/minigrid_rerun_check.py --runs runs/lava_rerun --env lava
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path


def rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", required=True)
    parser.add_argument("--env", default="lava")
    parser.add_argument("--committed", default="results/minigrid/curves")
    args = parser.parse_args()
    out: dict[str, object] = {"env": args.env, "runs": args.runs, "per_run": []}
    for algo in ("ppo", "xgx"):
        for seed in (0, 1, 2):
            name = f"{args.env}__{algo}__{seed}"
            a = rows(Path(args.committed) / f"{name}.csv")
            b = rows(Path(args.runs) / name / "curve.csv")
            n = min(len(a), len(b)) - 1
            same = all(
                a[i]["frames"] == b[i]["frames"] and a[i]["train_return"] == b[i]["train_return"]
                for i in range(n)
            )
            out["per_run"].append(  # type: ignore[attr-defined]
                {
                    "run": name,
                    "rows_compared": n,
                    "identical_before_last_update": same,
                    "committed_final": {
                        "frames": int(a[-1]["frames"]),
                        "return": float(a[-1]["train_return"]),
                    },
                    "rerun_final": {
                        "frames": int(b[-1]["frames"]),
                        "return": float(b[-1]["train_return"]),
                    },
                }
            )
    sys.stdout.write(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
