"""benchmarks/stop_owner_report.py's Table 2 on hand-made `xgx eval` summaries: the issue's three
checks ((c) above its IL start, (c) above (b) with intervals apart, (c) against frontier on test
at 1.1x its SPL), the cost column from sessions.jsonl, and rows not run yet left as dashes."""

from __future__ import annotations

import json
from pathlib import Path

from benchmark_scripts import load

sor = load("stop_owner_report")


def summary(success: float, ci: tuple[float, float], spl: float) -> dict:
    return {
        "success": success,
        "success_ci95": list(ci),
        "spl": spl,
        "spl_ci95": [spl - 0.03, spl + 0.03],
    }


def write(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))


def test_table2_checks(tmp_path: Path) -> None:
    write(
        tmp_path / "eval_il_explorer_as_exploit_handover_frontier.json",
        summary(0.86, (0.83, 0.89), 0.44),
    )
    write(tmp_path / "eval_scale_xgx_exploit_behaviour_s0.json", summary(0.90, (0.87, 0.93), 0.46))
    write(tmp_path / "eval_scale_ppo_explorer_s0.json", summary(0.80, (0.76, 0.84), 0.40))
    # seed 1: above (b) but the intervals overlap, and below its start in SPL
    write(tmp_path / "eval_scale_xgx_exploit_behaviour_s1.json", summary(0.88, (0.84, 0.91), 0.43))
    write(tmp_path / "eval_scale_ppo_explorer_s1.json", summary(0.85, (0.81, 0.88), 0.42))
    write(
        tmp_path / "test/eval_scale_xgx_exploit_behaviour_s0.json",
        summary(0.90, (0.87, 0.93), 0.55),
    )
    write(tmp_path / "test/eval_frontier.json", summary(0.88, (0.85, 0.91), 0.50))  # 1.1x: 0.55
    write(tmp_path / "test/eval_frontier_handover_xgx.json", summary(0.90, (0.87, 0.93), 0.51))
    write(
        tmp_path / "scale/xgx_exploit_behaviour_s0/train.json",
        {"frames": 1536000, "finished": True},
    )
    pieces = [{"piece_seconds": 1800.0}, {"piece_seconds": 3600.0}]
    (tmp_path / "scale/xgx_exploit_behaviour_s0/sessions.jsonl").write_text(
        "\n".join(json.dumps(p) for p in pieces) + "\n"
    )
    lines, data, checks = sor.table2(tmp_path)
    assert checks == [
        "(c) seed 0 above its IL start on val in success and SPL: True (0.900/0.460 vs 0.860/0.440)",
        "(c) seed 0 above (b) seed 0 in val success, intervals apart: True",
        "(c) seed 0 on test: success >= frontier's and SPL >= 1.1x: True (0.900/0.550 vs 0.880/0.550)",
        "(c) seed 0 on test: success >= frontier_handover_xgx's and SPL >= 1.1x: False "
        "(0.900/0.550 vs 0.900/0.561)",
        "(c) seed 1 above its IL start on val in success and SPL: False (0.880/0.430 vs 0.860/0.440)",
        "(c) seed 1 above (b) seed 1 in val success, intervals apart: False",
    ]
    row_c0 = next(x for x in lines if x.startswith("| (c) XGX") and "| 0 |" in x)
    assert "1536000 (2 piece(s), 1.5 h)" in row_c0
    assert row_c0.endswith("| 0.900 [0.870, 0.930] | 0.550 [0.520, 0.580] |")
    row_c1 = next(x for x in lines if x.startswith("| (c) XGX") and "| 1 |" in x)
    assert row_c1.endswith("| - | - |") and "unfinished" in row_c1
    assert data["c s0"]["test"]["spl"] == 0.55 and "test" not in data["c s1"]
    assert not any(x.startswith("| (a)") and "0." in x.split("|")[4] for x in lines)


def test_table2_under_the_clear_line_rule_reads_its_own_evaluations(tmp_path: Path) -> None:
    """The second Table 2 reads eval_NAME_clear_line.json for every row with an exploit module
    and its references; row (a) has none, so both tables show its one evaluation."""
    write(
        tmp_path / "eval_il_explorer_as_exploit_handover_frontier.json",
        summary(0.86, (0.83, 0.89), 0.44),
    )
    write(
        tmp_path / "eval_il_explorer_as_exploit_handover_frontier_clear_line.json",
        summary(0.89, (0.86, 0.92), 0.45),
    )
    write(tmp_path / "eval_scale_xgx_exploit_behaviour_s0.json", summary(0.90, (0.87, 0.93), 0.46))
    write(
        tmp_path / "eval_scale_xgx_exploit_behaviour_s0_clear_line.json",
        summary(0.94, (0.91, 0.96), 0.48),
    )
    write(tmp_path / "eval_scale_ppo_explorer_s0_noexploit.json", summary(0.50, (0.45, 0.55), 0.30))
    lines, data, checks = sor.table2(tmp_path, "clear_line")
    assert "clear-line" in lines[0]
    assert data["c s0"]["val"]["success"] == 0.94
    assert data["a s0"]["val"]["success"] == 0.50  # the same evaluation in both tables
    assert checks[0] == (
        "(c) seed 0 above its IL start on val in success and SPL: True (0.940/0.480 vs 0.890/0.450)"
    )
    default_lines, default_data, _ = sor.table2(tmp_path)
    assert default_data["c s0"]["val"]["success"] == 0.90
    assert "rules the runs trained with" in default_lines[0]
