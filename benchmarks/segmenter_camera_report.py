"""The learned segmenter's operating point at the paper's 640x480 camera: the table of
`benchmarks/segmenter_camera.sh` (JSON out).

    .venv/bin/python benchmarks/segmenter_camera_report.py OUT_DIR

Reads OUT_DIR/NAME.json (an `xgx eval` summary) and OUT_DIR/NAME_episodes.jsonl.gz for each
row of `ROWS` that exists, and the 128x128 references of `REFERENCES`. Writes
OUT_DIR/table.json: per row success and SPL with their 95% intervals, the failure classes
(`xgx.eval.failures`) and the erosion the exploit module ran with; the paired difference in
success and SPL of the scaled erosion against the unscaled one over the same episodes (mean and
95% interval of the per-episode differences); and whether the default (the recorded erosion,
scaled by the agent) gave the same records, traces included, as the scaled erosion given
explicitly, on the episodes the check ran; and whether at 128x128 (the point's own camera) the
default gave the records of before this change (`check_128`).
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
    "seg_erode3": "learned segmenter, the mask eroded by 3 frame pixels (what ran before: the "
    "recorded 3 taken as frame pixels, 0.6 of the segmenter's 128-pixel-wide input)",
    "seg_erode15": "learned segmenter, eroded by 15 frame pixels (the recorded 3 pixels of the "
    "segmenter's input, scaled by 640 / 128: what the agent runs by default now)",
    "gt": "ground-truth semantics (the module's default erosion, 0)",
    "seg_robot": "learned segmenter, the robot's exploit module (xgx.runtime.navigator."
    "ROBOT_MODULE: goal_erode_px=1 in frame pixels, axes_chord_samples=8), as the Navigator runs",
    "seg_robot_erode15": "learned segmenter, the robot's module with the point's scaled erosion "
    "(15 frame pixels) instead of its 1",
    "cameras_seg": "the segmenter taught the 4:3 camera too (../segmenter_cameras/candidate.pt) "
    "at the shipped one's point, eroded by 15 frame pixels",
    "cameras_seg_128": "the same at 128x128 (eroded by 3 pixels)",
    "seg_strict": "the shipped segmenter with stricter goal evidence (4 frames at 0.97, the "
    "sweep's strictest), eroded by 15 frame pixels, the 5 m hand-over",
}
REFERENCES = {
    "seg_128": "results/objectnav/policy_runtime/seg_onnxruntime",
    "gt_128": "results/objectnav/policy_runtime/gt_onnxruntime",
}
"""the same agent on the same episodes at its 128x128 training camera (policy_runtime/)"""
PAIRS = {
    "erode15_minus_erode3": ("seg_erode3", "seg_erode15"),
    "robot_erode15_minus_robot": ("seg_robot", "seg_robot_erode15"),
    "cameras_minus_shipped": ("seg_erode15", "cameras_seg"),
    "cameras_minus_shipped_128": ("seg_128", "cameras_seg_128"),
    "strict_minus_shipped": ("seg_erode15", "seg_strict"),
}
"""b - a over the same episodes: NAME: (a, b), each a row or a reference"""


def load_records(stem: str) -> dict[str, dict[str, Any]]:
    with gzip.open(f"{stem}_episodes.jsonl.gz", "rt") as f:
        return {r["episode_id"]: r for r in map(json.loads, f) if r}


def row(stem: str) -> dict[str, Any]:
    summary = json.loads(Path(f"{stem}.json").read_text())
    records = list(load_records(stem).values())
    point = summary.get("operating_point") or {}
    return {
        "episodes": len(records),
        "success": summary["success"],
        "success_ci95": summary["success_ci95"],
        "spl": summary["spl"],
        "spl_ci95": summary["spl_ci95"],
        "goal_erode_px": point.get("goal_erode_px"),
        "goal_erode_from": (point.get("from") or {}).get("goal_erode_px"),
        "goal_erode_frame_px": point.get("goal_erode_frame_px", point.get("goal_erode_px")),
        "camera": summary.get("camera"),
        "seconds": summary.get("seconds"),
        "failures": breakdown(records),
        "command": summary.get("command"),
    }


def main(out: Path) -> dict[str, Any]:
    table: dict[str, Any] = {"rows": {}, "references_128": {}}
    for name, what in ROWS.items():
        if (out / f"{name}.json").exists():
            table["rows"][name] = {"what": what, **row(str(out / name))}
    for name, stem in REFERENCES.items():
        if Path(f"{stem}.json").exists():
            table["references_128"][name] = {"from": f"{stem}.json", **row(stem)}
    stems = {name: str(out / name) for name in table["rows"]}
    stems.update({n: s for n, s in REFERENCES.items() if n in table["references_128"]})
    for pair, (first, second) in PAIRS.items():
        if {first, second} <= set(stems):
            a, b = load_records(stems[first]), load_records(stems[second])
            table[pair] = {k: paired_difference(a, b, k) for k in ("success", "spl")}
            table[pair]["gained"] = sum(b[k]["success"] > a[k]["success"] for k in a if k in b)
            table[pair]["lost"] = sum(b[k]["success"] < a[k]["success"] for k in a if k in b)
    if "erode15_minus_erode3" in table:
        e = table["erode15_minus_erode3"]
        table["episodes_changed"] = e["gained"] + e["lost"]
    if (out / "seg_default_check.json").exists() and "seg_erode15" in table["rows"]:
        check = load_records(str(out / "seg_default_check"))
        full = load_records(str(out / "seg_erode15"))
        differing = [k for k in check if check[k] != full.get(k)]  # traces included
        summary = json.loads((out / "seg_default_check.json").read_text())
        table["default_check"] = {
            "episodes": len(check),
            "identical_to_seg_erode15": not differing,
            "differing": differing,
            "operating_point": summary.get("operating_point"),
            "command": summary.get("command"),
        }
    if (out / "seg_128_check.json").exists():
        check = load_records(str(out / "seg_128_check"))
        before = load_records(REFERENCES["seg_128"])

        def untraced(r: dict[str, Any] | None) -> dict[str, Any] | None:
            return None if r is None else {k: v for k, v in r.items() if k != "trace"}

        differing = [k for k in check if untraced(check[k]) != untraced(before.get(k))]
        summary = json.loads((out / "seg_128_check.json").read_text())
        table["check_128"] = {
            "episodes": len(check),
            "compared_with": f"{REFERENCES['seg_128']}_episodes.jsonl.gz (no traces: "
            "'trace' left out)",
            "identical": not differing,
            "differing": differing,
            "operating_point": summary.get("operating_point"),
            "command": summary.get("command"),
        }
    (out / "table.json").write_text(json.dumps(table, indent=1) + "\n")
    return table


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    print(json.dumps(main(Path(sys.argv[1])), indent=1))
