"""benchmarks/prior_teacher_report.py on hand-made `xgx eval` outputs: the rows found in the
route's folder and in the references' folder, the SPL ratio to frontier, a paired difference
(hand-computed), success and SPL per goal category, and rows not run left out."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmark_scripts import load
from test_inference_report import write_row

report = load("prior_teacher_report")


def test_rows_ratios_and_pairs(tmp_path: Path) -> None:
    refs, out = tmp_path / "refs", tmp_path / "out"
    refs.mkdir()
    out.mkdir()
    write_row(refs, "val_frontier", [1, 0, 1, 1], [0.5, 0.0, 0.5, 0.5])
    write_row(refs, "val_frontier_object_prior_stale20", [1, 1, 1, 1], [0.6, 0.5, 0.5, 0.6])
    write_row(out, "eval_il_explorer_as_exploit", [1, 1, 0, 1], [0.4, 0.5, 0.0, 0.6])
    table = report.main(out, refs)
    assert set(table["rows"]) == {"frontier", "teacher", "il_prior"}  # the others: not run
    assert table["rows"]["il_prior"]["spl_over_frontier"] == pytest.approx(0.375 / 0.375)
    assert table["rows"]["teacher"]["spl_over_frontier"] == pytest.approx(0.55 / 0.375)
    assert set(table["pairs"]) == {"il_prior_minus_teacher", "il_prior_minus_frontier"}
    diff = table["pairs"]["il_prior_minus_teacher"]  # SPL: -0.2, 0, -0.5, 0
    assert diff["spl"]["mean"] == pytest.approx(-0.175)
    assert diff["success"]["mean"] == pytest.approx(-0.25)
    assert (diff["gained"], diff["lost"]) == (0, 1)
    assert (out / "table.md").read_text().count("\n| il_prior | IL start") == 1
    # episodes 0, 2 are toilets, 1, 3 beds (test_inference_report.write_row)
    assert table["by_category"]["toilet"]["il_prior"] == {"success": 0.5, "spl": pytest.approx(0.2)}
    assert table["by_category"]["bed"]["episodes"] == 2
