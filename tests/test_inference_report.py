"""benchmarks/inference_report.py on hand-made `xgx eval` outputs: the paired differences over
the same episodes (hand-computed), gained and lost episodes, the SPL ratios to frontier under its
own hand-over and at the row's distance, success and SPL per goal category, and rows not run
left out."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from benchmark_scripts import load

report = load("inference_report")


def write_row(out: Path, stem: str, successes: list[int], spls: list[float]) -> None:
    n = len(successes)
    summary = {
        "success": sum(successes) / n,
        "success_ci95": [0.0, 1.0],
        "spl": sum(spls) / n,
        "spl_ci95": [0.0, 1.0],
        "num_steps": 100.0,
        "collisions": 1.0,
        "handover": "frontier",
        "command": f"xgx eval ... {stem}",
    }
    (out / f"{stem}.json").write_text(json.dumps(summary))
    records = [
        {
            "episode_id": str(i),
            "object_category": ("toilet", "bed")[i % 2],
            "success": float(s),
            "spl": spl,
            "num_steps": 50 if s else 500,
            "called_stop": bool(s),
            "distance_to_goal": 0.0 if s else 3.0,
        }
        for i, (s, spl) in enumerate(zip(successes, spls, strict=True))
    ]
    with gzip.open(out / f"{stem}_episodes.jsonl.gz", "wt") as f:
        f.writelines(json.dumps(r) + "\n" for r in records)


def test_pairs_and_ratios(tmp_path: Path) -> None:
    write_row(tmp_path, "val_s0", [1, 1, 0, 1], [0.4, 0.5, 0.0, 0.6])
    write_row(tmp_path, "val_s0_delta7", [1, 1, 1, 0], [0.5, 0.5, 0.4, 0.0])
    write_row(tmp_path, "val_frontier", [1, 0, 1, 1], [0.5, 0.0, 0.5, 0.5])
    write_row(tmp_path, "val_frontier_delta7", [1, 1, 1, 1], [0.5, 0.5, 0.5, 0.5])
    table = report.main(tmp_path)
    val = table["val"]
    assert set(val["rows"]) == {"s0", "s0_delta7", "frontier", "frontier_delta7"}
    assert table["test"]["rows"] == {}  # not run: left out
    diff = val["pairs"]["s0_delta7_minus_s0"]
    # per-episode SPL differences 0.1, 0, 0.4, -0.6: mean -0.025, sample sd 0.4193
    assert diff["spl"]["mean"] == pytest.approx(-0.025)
    half = 1.96 * 0.41932 / 2
    assert diff["spl"]["ci95"] == pytest.approx([-0.025 - half, -0.025 + half], abs=1e-4)
    assert (diff["gained"], diff["lost"]) == (1, 1)
    assert diff["success"]["mean"] == 0.0
    ratios = val["spl_over_frontier"]
    assert ratios["s0"] == {
        "own_handover": pytest.approx(0.375 / 0.375),
        "same_distance": pytest.approx(1.0),
    }
    assert ratios["s0_delta7"]["own_handover"] == pytest.approx(0.35 / 0.375)
    assert ratios["s0_delta7"]["same_distance"] == pytest.approx(0.35 / 0.5)
    # per goal category (episodes 0, 2 are toilets, 1, 3 beds), for the rows it lists
    cats = val["by_category"]
    assert set(cats) == {"bed", "toilet"} and set(cats["bed"]) == {"episodes", "frontier", "s0"}
    assert cats["toilet"]["s0"] == {"success": 0.5, "spl": pytest.approx(0.2)}
    assert cats["bed"]["frontier"] == {"success": 0.5, "spl": pytest.approx(0.25)}
    assert cats["bed"]["episodes"] == 2
    assert "default_check" not in table  # not run
    write_row(tmp_path, "val_default_check", [1, 1], [0.5, 0.5])  # s0_delta7's first two
    assert report.main(tmp_path)["default_check"]["identical_to_s0_delta7"] is True
    write_row(tmp_path, "val_default_check", [0, 1], [0.0, 0.5])  # episode 0 differs
    check = report.main(tmp_path)["default_check"]
    assert (check["episodes"], check["identical_to_s0_delta7"]) == (2, False)
    assert check["differing"] == ["0"]
    md = (tmp_path / "table.md").read_text()
    assert "| `s0_delta7_minus_s0` | 0.000" in md
    assert json.loads((tmp_path / "table.json").read_text())["val"]["rows"]["s0"]["episodes"] == 4
