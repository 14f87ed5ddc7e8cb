"""Whether two evaluations' per-episode records are identical, and where they differ.

    python benchmarks/compare_episodes.py A.jsonl[.gz] B.jsonl[.gz] [--ignore KEY,...]

Records are matched by `episode_id`; every key is compared except the ignored ones (e.g.
`trace`, or a key only the newer code writes). Prints JSON: counts, `identical`, and the first
differing records' differing keys; exits 0 either way (a report, not a test).
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path
from typing import Any


def load(path: str) -> dict[str, dict[str, Any]]:
    opener = gzip.open if path.endswith(".gz") else open
    with opener(Path(path), "rt") as f:
        return {r["episode_id"]: r for r in map(json.loads, f) if r}


def compare(a: dict[str, dict[str, Any]], b: dict[str, dict[str, Any]], ignore: set[str]) -> list:
    differing = []
    for key in sorted(
        set(a) | set(b), key=lambda s: (not s.isdigit(), int(s) if s.isdigit() else s)
    ):
        ra, rb = a.get(key), b.get(key)
        if ra is None or rb is None:
            differing.append({"episode_id": key, "missing_in": "a" if ra is None else "b"})
            continue
        keys = sorted((set(ra) | set(rb)) - ignore)
        diff = {k: [ra.get(k), rb.get(k)] for k in keys if ra.get(k) != rb.get(k)}
        if diff:
            differing.append({"episode_id": key, **diff})
    return differing


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--ignore", default="", help="comma-separated record keys to skip")
    args = parser.parse_args()
    ignore = {k for k in args.ignore.split(",") if k}
    a, b = load(args.a), load(args.b)
    differing = compare(a, b, ignore)
    out = {
        "a": args.a,
        "b": args.b,
        "episodes_a": len(a),
        "episodes_b": len(b),
        "ignored": sorted(ignore),
        "identical": not differing,
        "differing": len(differing),
        "first_differences": [{k: v for k, v in d.items() if k != "trace"} for d in differing[:3]],
    }
    sys.stdout.write(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
