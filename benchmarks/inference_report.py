"""The table of `benchmarks/inference.sh`: the shipped XGX agent's inference choices (JSON and
Markdown out).

    .venv/bin/python benchmarks/inference_report.py OUT_DIR

Reads OUT_DIR/SPLIT_NAME.json (an `xgx eval` summary) and OUT_DIR/SPLIT_NAME_episodes.jsonl.gz
for every row of `ROWS` that exists. Writes OUT_DIR/table.json and OUT_DIR/table.md: per row
success and SPL with their 95% intervals, steps, collisions and the failure classes
(`xgx.eval.failures`); the paired difference (b - a over the same episodes: mean and a normal
95% interval of the per-episode differences, episodes gained and lost) of each pair of
`PAIRS`; and each XGX row's SPL as a multiple of frontier's on the same split, under frontier's
own hand-over and under the same hand-over distance as the row; and whether the shipped
agent's default (`val_default_check`, no hand-over option: the distance its checkpoint records)
gave the records of `val_s0_delta7` (7 m given as an option) on the episodes the check ran.
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path
from typing import Any

from xgx.eval.failures import breakdown
from xgx.task.metrics import paired_difference

ROWS = {
    "s0": "(c) seed 0, the shipped agent (xgx_cpu.pt): its defaults (the frontier expert's "
    "hand-over at goal range <= 5 m, sampling at temperature 1)",
    "s0_temp0.5": "(c) seed 0, sampling at temperature 0.5",
    "s0_temp0.7": "(c) seed 0, sampling at temperature 0.7",
    "s0_unstick": "(c) seed 0, no MOVE_FORWARD right after one that moved < 0.1 m",
    "s0_unstick_temp0.5": "(c) seed 0, unstick and temperature 0.5",
    "s0_delta7": "(c) seed 0, hand-over at goal range <= 7 m",
    "s0_delta9": "(c) seed 0, hand-over at goal range <= 9 m",
    "s1": "(c) seed 1, its defaults",
    "s1_delta7": "(c) seed 1, hand-over at 7 m",
    "il_start": "the RL start (IL, converted to stop_owner=exploit, frontier's hand-over)",
    "il_start_delta7": "the RL start, hand-over at 7 m",
    "frontier": "frontier, its own hand-over (goal range <= 5 m)",
    "frontier_delta7": "frontier, hand-over at 7 m",
    "seg_s0": "(c) seed 0 with the learned segmenter at its recorded operating point",
    "seg_s0_delta7": "the same, hand-over at 7 m",
    "spl_s0": "extra, a shaped reward: (c) seed 0's recipe paid its episodes' SPL instead of "
    "success (--reward spl), hand-over at 5 m",
    "spl_s0_delta7": "the same, hand-over at 7 m",
    "frontier_prior_oracle": "bound: frontier choosing frontiers by P(goal | room kind), "
    "every room's kind known (privileged, xgx.agents.room_prior), hand-over at 5 m",
    "frontier_prior_seen": "bound: the same, a room's kind known once >= 2 m^2 of it is seen",
    "frontier_prior_nearest": "check: the same code with no prior (weight 0: nearest frontier)",
    "frontier_prior_oracle_delta7": "bound: the oracle room prior, hand-over at 7 m",
    "frontier_object_prior": "frontier choosing frontiers by the goal categories seen near them "
    "(xgx.agents.object_prior, not privileged), hand-over at 5 m",
    "frontier_object_prior_delta7": "the same, hand-over at 7 m",
    "frontier_stale20": "frontier dropping the frontiers it stays within 2 m of for 20 steps "
    "unresolved (stale_steps=20), hand-over at 5 m",
    "frontier_object_prior_stale20": "the object-prior frontier with stale_steps=20, 5 m",
}
PAIRS = {
    **{f"{name}_minus_s0": ("s0", name) for name in ROWS if name.startswith("s0_")},
    "s1_delta7_minus_s1": ("s1", "s1_delta7"),
    "il_start_delta7_minus_il_start": ("il_start", "il_start_delta7"),
    "frontier_delta7_minus_frontier": ("frontier", "frontier_delta7"),
    "seg_s0_delta7_minus_seg_s0": ("seg_s0", "seg_s0_delta7"),
    "s0_minus_il_start": ("il_start", "s0"),
    "s0_delta7_minus_il_start_delta7": ("il_start_delta7", "s0_delta7"),
    "s0_delta7_minus_frontier": ("frontier", "s0_delta7"),
    "s0_delta7_minus_frontier_delta7": ("frontier_delta7", "s0_delta7"),
    "spl_s0_minus_s0": ("s0", "spl_s0"),
    "spl_s0_delta7_minus_s0_delta7": ("s0_delta7", "spl_s0_delta7"),
    "spl_s0_delta7_minus_frontier_delta7": ("frontier_delta7", "spl_s0_delta7"),
    "spl_s0_minus_frontier": ("frontier", "spl_s0"),
    **{
        f"{name}_minus_frontier": ("frontier", name)
        for name in (
            "frontier_prior_oracle",
            "frontier_prior_seen",
            "frontier_prior_nearest",
            "frontier_object_prior",
            "frontier_stale20",
            "frontier_object_prior_stale20",
        )
    },
    "frontier_object_prior_delta7_minus_frontier_delta7": (
        "frontier_delta7",
        "frontier_object_prior_delta7",
    ),
    "frontier_prior_oracle_delta7_minus_frontier_delta7": (
        "frontier_delta7",
        "frontier_prior_oracle_delta7",
    ),
}
"""b - a over the same episodes of one split: NAME: (a, b)"""
SPLITS = ("val", "test")


def load_records(stem: Path) -> dict[str, dict[str, Any]]:
    with gzip.open(f"{stem}_episodes.jsonl.gz", "rt") as f:
        return {r["episode_id"]: r for r in (json.loads(line) for line in f if line.strip())}


def row(stem: Path, what: str) -> dict[str, Any]:
    summary = json.loads(Path(f"{stem}.json").read_text())
    records = list(load_records(stem).values())
    return {
        "what": what,
        "episodes": len(records),
        "success": summary["success"],
        "success_ci95": summary["success_ci95"],
        "spl": summary["spl"],
        "spl_ci95": summary["spl_ci95"],
        "num_steps": summary["num_steps"],
        "collisions": summary["collisions"],
        "failures": breakdown(records),
        "handover": summary.get("handover"),
        "seconds": summary.get("seconds"),
        "command": summary.get("command"),
    }


def pair(a: dict[str, dict[str, Any]], b: dict[str, dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {k: paired_difference(a, b, k) for k in ("success", "spl", "num_steps")}
    out["gained"] = sum(b[k]["success"] > a[k]["success"] for k in a if k in b)
    out["lost"] = sum(b[k]["success"] < a[k]["success"] for k in a if k in b)
    return out


def spl_ratios(rows: dict[str, dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Each XGX row's SPL over frontier's with its own hand-over (`own_handover`) and over
    frontier's at the row's hand-over distance (`same_distance`); the rows of other distances
    than 5 and 7 m have no `same_distance`."""
    out = {}
    for name, r in rows.items():
        if not name.startswith(("s0", "s1", "spl_s0", "frontier_prior", "frontier_object_prior")):
            continue
        if name.endswith("_delta7"):
            same = "frontier_delta7"
        elif name in ("s0", "s1", "spl_s0") or name.startswith(
            ("frontier_prior", "frontier_object_prior")
        ):
            same = "frontier"
        else:
            same = ""
        ratios = {}
        if "frontier" in rows:
            ratios["own_handover"] = r["spl"] / rows["frontier"]["spl"]
        if same in rows:
            ratios["same_distance"] = r["spl"] / rows[same]["spl"]
        out[name] = ratios
    return out


CATEGORY_ROWS = (
    "frontier",
    "frontier_prior_oracle",
    "frontier_prior_seen",
    "frontier_object_prior",
    "s0",
)
"""rows whose success and SPL the report gives per goal category"""


def by_category(records: dict[str, dict[str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per goal category: episodes, and success and SPL of each `CATEGORY_ROWS` row present."""
    present = [n for n in CATEGORY_ROWS if n in records]
    if len(present) < 2:
        return {}
    ref = records[present[0]]
    out: dict[str, dict[str, Any]] = {}
    for cat in sorted({r["object_category"] for r in ref.values()}):
        ids = [k for k, r in ref.items() if r["object_category"] == cat]
        out[cat] = {"episodes": len(ids)}
        for n in present:
            rs = [records[n][k] for k in ids if k in records[n]]
            out[cat][n] = {
                "success": sum(r["success"] for r in rs) / len(rs),
                "spl": sum(r["spl"] for r in rs) / len(rs),
            }
    return out


def default_check(check: Path, explicit: Path) -> dict[str, Any]:
    """Whether the records of `check` equal those of `explicit` on the episodes it ran."""
    ran, full = load_records(check), load_records(explicit)
    summary = json.loads(Path(f"{check}.json").read_text())
    differing = sorted(k for k in ran if ran[k] != full.get(k))
    return {
        "episodes": len(ran),
        "identical_to_s0_delta7": not differing,
        "differing": differing,
        "handover_distance": summary.get("handover_distance"),
        "command": summary.get("command"),
    }


def interval(value: float, ci: list[float]) -> str:
    return f"{value:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"


def markdown(table: dict[str, Any]) -> str:
    lines = ["# The shipped XGX agent's inference choices (benchmarks/inference.sh)", ""]
    for split in SPLITS:
        rows = table[split]["rows"]
        if not rows:
            continue
        lines += [
            f"## {split}",
            "",
            "| row | success [95% CI] | SPL [95% CI] | steps | collisions | failures |",
            "|---|---|---|---|---|---|",
        ]
        for name, r in rows.items():
            fails = ", ".join(f"{k} {v}" for k, v in sorted(r["failures"].items()))
            lines.append(
                f"| `{name}`: {r['what']} | {interval(r['success'], r['success_ci95'])} | "
                f"{interval(r['spl'], r['spl_ci95'])} | {r['num_steps']:.1f} | "
                f"{r['collisions']:.1f} | {fails} |"
            )
        lines += [
            "",
            "| paired (b - a) | success [95% CI] | SPL [95% CI] | gained / lost |",
            "|---|---|---|---|",
        ]
        for name, p in table[split]["pairs"].items():
            s, spl = p["success"], p["spl"]
            lines.append(
                f"| `{name}` | {interval(s['mean'], s['ci95'])} | "
                f"{interval(spl['mean'], spl['ci95'])} | {p['gained']} / {p['lost']} |"
            )
        ratios = table[split]["spl_over_frontier"]
        if ratios:
            lines += [
                "",
                "| XGX row | SPL / frontier's (its own hand-over) | SPL / frontier's at the row's "
                "hand-over distance |",
                "|---|---|---|",
            ]
            for name, r in ratios.items():
                cells = [
                    f"{r[k]:.3f}" if k in r else "-" for k in ("own_handover", "same_distance")
                ]
                lines.append(f"| `{name}` | {cells[0]} | {cells[1]} |")
        cats = table[split].get("by_category") or {}
        if cats:
            names = [n for n in CATEGORY_ROWS if n in next(iter(cats.values()))]
            lines += [
                "",
                "| goal category | episodes | "
                + " | ".join(f"`{n}` success / SPL" for n in names)
                + " |",
                "|---|---|" + "---|" * len(names),
            ]
            for cat, c in cats.items():
                cells = [f"{c[n]['success']:.3f} / {c[n]['spl']:.3f}" for n in names]
                lines.append(f"| {cat} | {c['episodes']} | " + " | ".join(cells) + " |")
        lines.append("")
    check = table.get("default_check")
    if check:
        lines += [
            "## The shipped agent's default",
            "",
            f"No hand-over option, {check['episodes']} val episodes: "
            f"`handover_distance` {check['handover_distance']}; records identical to "
            f"`val_s0_delta7`'s: {check['identical_to_s0_delta7']}.",
            "",
        ]
    return "\n".join(lines)


def main(out: Path) -> dict[str, Any]:
    table: dict[str, Any] = {}
    for split in SPLITS:
        stems = {name: out / f"{split}_{name}" for name in ROWS}
        present = {n: s for n, s in stems.items() if Path(f"{s}.json").exists()}
        rows = {n: row(s, ROWS[n]) for n, s in present.items()}
        records = {n: load_records(s) for n, s in present.items()}
        pairs = {
            name: pair(records[a], records[b])
            for name, (a, b) in PAIRS.items()
            if a in records and b in records
        }
        table[split] = {
            "rows": rows,
            "pairs": pairs,
            "spl_over_frontier": spl_ratios(rows),
            "by_category": by_category(records),
        }
    check = out / "val_default_check"
    if Path(f"{check}.json").exists() and "s0_delta7" in table["val"]["rows"]:
        table["default_check"] = default_check(check, out / "val_s0_delta7")
    (out / "table.json").write_text(json.dumps(table, indent=1) + "\n")
    (out / "table.md").write_text(markdown(table))
    return table


if __name__ == "__main__":
    main(Path(sys.argv[1]))
