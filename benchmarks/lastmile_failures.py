"""The failures of a last-mile evaluation, split by who stopped (issue 18).

The failure classes of `xgx.eval.failures` read a STOP beside another category's object as
`stopped_at_wrong_object`, whoever called it. On the last-mile starts the explorer is the scan
explorer (`xgx.agents.composite.ScanExplorer`): it turns on the spot for one rotation and then
STOPs, giving up. The starts are in rooms full of objects, so its give-up often lands beside
another category's object although the switch never fired: a goal never confirmed, not a
confusion. This splits every class by who called STOP (`stopped_by`: the exploit module, the
explorer, or nobody: the step limit) and whether the switch ever fired, and lists the goal and
the other category of each stop at a wrong object; with the nearer look (`verify_steps`), how
many episodes looked and for how many steps.

    .venv/bin/python benchmarks/lastmile_failures.py EPISODES.jsonl[.gz] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from xgx.eval.failures import classify


def read_records(path: str) -> list[dict[str, Any]]:
    """The per-episode records of `path` (JSON lines, gzip if it ends in .gz)."""
    opener: Any = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        return [json.loads(line) for line in f if line.strip()]


def who_stopped(record: dict[str, Any]) -> str:
    """'exploit', 'explorer (switch fired)', 'explorer (switch never fired)' or 'nobody'."""
    by = record.get("stopped_by")
    if by == "exploit":
        return "exploit"
    if by is None:
        return "nobody"
    return f"explorer (switch {'fired' if record.get('switched') else 'never fired'})"


def analyse(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Failure classes by who stopped, the wrong objects' category pairs, the looks."""
    by_class: dict[str, Counter[str]] = {}
    pairs: Counter[str] = Counter()
    for r in records:
        kind = classify(r)
        if kind == "success":
            continue
        by_class.setdefault(kind, Counter())[who_stopped(r)] += 1
        if kind == "stopped_at_wrong_object":
            pairs[f"{r['object_category']} -> {r.get('stop_other_category')}"] += 1
    looked = [r for r in records if r.get("verify_steps")]
    return {
        "episodes": len(records),
        "success": sum(bool(r["success"]) for r in records),
        "failures": {
            k: {"total": sum(c.values()), "stopped_by": dict(c.most_common())}
            for k, c in sorted(by_class.items(), key=lambda kc: -sum(kc[1].values()))
        },
        "wrong_object_pairs": dict(pairs.most_common()),
        "looked": {
            "episodes": len(looked),
            "successes": sum(bool(r["success"]) for r in looked),
            "verify_steps": sum(int(r["verify_steps"]) for r in looked),
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("episodes", help="an evaluation's episodes.jsonl (or .jsonl.gz)")
    parser.add_argument("--out", default=None, help="also write the JSON here")
    args = parser.parse_args(argv)
    report = {
        "command": " ".join(["python", "benchmarks/lastmile_failures.py", *(argv or sys.argv[1:])]),
        "source": args.episodes,
        **analyse(read_records(args.episodes)),
    }
    text = json.dumps(report, indent=2) + "\n"
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
