"""The table of `benchmarks/prior_teacher.sh` (issue 21, the teacher route), JSON and Markdown out.

    .venv/bin/python benchmarks/prior_teacher_report.py [OUT_DIR]

Reads the route's evaluations in OUT_DIR (results/objectnav/prior_teacher: eval_NAME.json and
eval_NAME_episodes.jsonl.gz, `xgx eval` summaries and their records) and the references of
results/objectnav/inference/ on the same 400 val episodes (frontier, the teacher, and the frontier
-taught IL start and (c) of results/objectnav/stop_owner/). Writes OUT_DIR/table.json and
OUT_DIR/table.md: per row success and SPL with their 95% intervals, the SPL as a multiple of
frontier's, the failure classes, the paired differences (b - a over the same episodes), and
success and SPL per goal category.
Every row runs the exploit module's defaults (clear_line) with the frontier expert's hand-over
(goal range <= 5 m).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _sibling(name: str) -> Any:
    """benchmarks/NAME.py as a module (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_INFERENCE = _sibling("inference_report")  # its row, records and pair readers
load_records, pair, row = _INFERENCE.load_records, _INFERENCE.pair, _INFERENCE.row
REFS = ROOT / "results/objectnav/inference"
ROWS = {  # name: (stem relative to its folder, inference reference?, what)
    "frontier": ("val_frontier", True, "frontier (the benchmark's baseline)"),
    "teacher": (
        "val_frontier_object_prior_stale20",
        True,
        "the new teacher: object-prior frontier, stale_steps=20",
    ),
    "il_frontier": ("val_il_start", True, "IL start cloned from frontier (stop_owner/), converted"),
    "c_frontier_s0": ("val_s0", True, "(c) seed 0 from that start, 1.536M frames (stop_owner/)"),
    "c_frontier_s1": ("val_s1", True, "(c) seed 1 from that start, 1.536M frames (stop_owner/)"),
    "il_prior": ("eval_il_explorer_as_exploit", False, "IL start cloned from the new teacher"),
    "il_prior_more": (
        "eval_il_more_explorer_as_exploit",
        False,
        "IL start cloned from the new teacher on 2.5x the demonstrations",
    ),
    "c_prior_s0": (
        "eval_scale_xgx_exploit_behaviour_s0",
        False,
        "(c) seed 0 from the new start, 1.536M frames",
    ),
}
PAIRS = {  # name: (a, b): b - a
    "il_prior_minus_il_frontier": ("il_frontier", "il_prior"),
    "il_prior_minus_teacher": ("teacher", "il_prior"),
    "il_prior_minus_frontier": ("frontier", "il_prior"),
    "il_prior_more_minus_il_prior": ("il_prior", "il_prior_more"),
    "il_prior_more_minus_teacher": ("teacher", "il_prior_more"),
    "il_prior_more_minus_frontier": ("frontier", "il_prior_more"),
    "c_prior_s0_minus_il_prior": ("il_prior", "c_prior_s0"),
    "c_prior_s0_minus_c_frontier_s0": ("c_frontier_s0", "c_prior_s0"),
    "c_prior_s0_minus_teacher": ("teacher", "c_prior_s0"),
    "c_prior_s0_minus_frontier": ("frontier", "c_prior_s0"),
}


def main(folder: str | Path = "results/objectnav/prior_teacher", refs: Path = REFS) -> dict:
    """Write OUT_DIR/table.{json,md}; return the table. Rows not run (no summary) are left out."""
    out = Path(folder)
    rows: dict[str, dict[str, Any]] = {}
    records: dict[str, dict[str, dict[str, Any]]] = {}
    for name, (base, is_ref, what) in ROWS.items():
        path = (refs if is_ref else out) / base
        if Path(f"{path}.json").exists():
            rows[name] = row(path, what)
            records[name] = load_records(path)
    frontier_spl = rows["frontier"]["spl"]
    for r in rows.values():
        r["spl_over_frontier"] = r["spl"] / frontier_spl
    pairs = {k: pair(records[a], records[b]) for k, (a, b) in PAIRS.items() if {a, b} <= set(rows)}
    table = {"rows": rows, "pairs": pairs, "by_category": by_category(records)}
    (out / "table.json").write_text(json.dumps(table, indent=1) + "\n")
    lines = markdown(rows, pairs) + category_markdown(table["by_category"])
    (out / "table.md").write_text("\n".join(lines) + "\n")
    return table


def markdown(rows: dict[str, dict[str, Any]], pairs: dict[str, dict[str, Any]]) -> list[str]:
    lines = [
        "| row | what | success [95% CI] | SPL [95% CI] | SPL / frontier's | failures |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        s, sl, sh = r["success"], *r["success_ci95"]
        p, pl, ph = r["spl"], *r["spl_ci95"]
        top = ", ".join(f"{k} {v}" for k, v in sorted(r["failures"].items(), key=lambda kv: -kv[1]))
        lines.append(
            f"| {name} | {r['what']} | {s:.3f} [{sl:.3f}, {sh:.3f}] | {p:.3f} [{pl:.3f}, {ph:.3f}]"
            f" | {r['spl_over_frontier']:.3f} | {top} |"
        )
    lines += ["", "| b - a | episodes | success [95% CI] | SPL [95% CI] | gained / lost |"]
    lines.append("|---|---|---|---|---|")
    for name, d in pairs.items():
        su, sp = d["success"], d["spl"]
        lines.append(
            f"| {name} | {su['episodes']} | {su['mean']:+.3f} [{su['ci95'][0]:+.3f}, "
            f"{su['ci95'][1]:+.3f}] | {sp['mean']:+.3f} [{sp['ci95'][0]:+.3f}, "
            f"{sp['ci95'][1]:+.3f}] | {d['gained']} / {d['lost']} |"
        )
    return lines


def by_category(records: dict[str, dict[str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per goal category: its episode count and each row's success and SPL over them."""
    cats = sorted({r["object_category"] for rs in records.values() for r in rs.values()})
    out: dict[str, dict[str, Any]] = {}
    for cat in cats:
        out[cat] = {}
        for name, rs in records.items():
            mine = [r for r in rs.values() if r["object_category"] == cat]
            out[cat]["episodes"] = len(mine)
            out[cat][name] = {
                "success": sum(float(r["success"]) for r in mine) / len(mine),
                "spl": sum(float(r["spl"]) for r in mine) / len(mine),
            }
    return out


def category_markdown(cats: dict[str, dict[str, Any]]) -> list[str]:
    if not cats:
        return []
    names = [k for k in next(iter(cats.values())) if k != "episodes"]
    lines = ["", "Success / SPL per goal category:", ""]
    lines += ["| category | episodes | " + " | ".join(names) + " |"]
    lines += ["|---|---|" + "---|" * len(names)]
    for cat, d in cats.items():
        cells = " | ".join(f"{d[n]['success']:.2f} / {d[n]['spl']:.3f}" for n in names)
        lines.append(f"| {cat} | {d['episodes']} | {cells} |")
    return lines


if __name__ == "__main__":
    main(*sys.argv[1:])
