"""benchmarks/robustness_report.py on hand-made `xgx eval` summaries: the table's numbers, the
issue's check at `low`, missing rows, the time estimate, and the script's rows agreeing with it."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from benchmark_scripts import load

ROOT = Path(__file__).resolve().parents[1]


rr = load("robustness_report")


def summary(success: float, ci: tuple[float, float], spl: float, episodes: int, **kw: Any) -> dict:
    return {
        "episodes": episodes,
        "success": success,
        "success_ci95": list(ci),
        "spl": spl,
        "spl_ci95": [spl - 0.02, spl + 0.02],
        "failures": kw.pop("failures", {}),
        "command": "xgx eval ...",
        **kw,
    }


def write(runs: Path, agent: str, condition: str, s: dict | None, lines: int = 0) -> None:
    folder = runs / f"robustness_{agent}_{condition.replace('=', '_')}"
    folder.mkdir(parents=True)
    if s is not None:
        (folder / "summary.json").write_text(json.dumps(s))
    if lines:
        (folder / "episodes.jsonl").write_text('{"episode_index": 0}\n' * lines)


@pytest.fixture
def runs(tmp_path: Path) -> Path:
    runs = tmp_path / "runs"
    runs.mkdir()
    write(runs, "exploit", "none", summary(0.974, (0.956, 0.985), 0.867, 500, failures={"x": 13}))
    write(runs, "exploit", "low", summary(0.904, (0.875, 0.927), 0.787, 500))
    write(runs, "exploit", "depth=low", summary(0.905, (0.856, 0.938), 0.79, 200))
    write(runs, "exploit_chord8", "low", summary(0.95, (0.928, 0.966), 0.84, 500))
    f_none = summary(0.855, (0.817, 0.886), 0.446, 400, failures={"timeout": 41, "other": 17})
    write(runs, "frontier", "none", f_none)
    fails = {"timeout": 60, "exploit_stopped_out_of_range": 20}
    write(runs, "frontier", "high", summary(0.6, (0.531, 0.665), 0.3, 200, failures=fails))
    write(runs, "xgx", "stretch", summary(0.2, (0.15, 0.26), 0.1, 200))
    write(runs, "xgx", "low", None, lines=3)  # interrupted before its summary
    return runs


def test_table_numbers_by_hand(runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    table = rr.report(runs, out)
    md = (out / "table.md").read_text()
    assert (out / "robustness.png").stat().st_size > 0
    assert "0.904 [0.875, 0.927] on 500 starts: meets 0.90; the interval straddles it" in md
    rows = {(r["agent"], r["condition"]): r for r in table["rows"]}
    assert len(rows) == len(rr.AGENTS) * len(rr.CONDITIONS) + 2 * len(rr.LOW_PARTS)
    assert rows["exploit", "low"]["success"] == 0.904
    # the row of the table: episodes, success and SPL with intervals, the change from none
    assert "| low | 500 | 0.904 [0.875, 0.927] | 0.787 [0.767, 0.807] | -0.070 |" in md
    assert "| high | 200 | 0.600 [0.531, 0.665] | 0.300 [0.280, 0.320] | -0.255 |" in md
    assert "| depth=low | 200 | 0.905 [0.856, 0.938] | 0.790 [0.770, 0.810] | -0.069 |" in md
    # failure classes in rule order, the successes counted from success x episodes
    assert (
        "| agent | condition | episodes | successes | exploit_stopped_out_of_range | timeout | other |"
        in md
    )
    assert "| frontier | high | 200 | 120 | 20 | 60 | 0 |" in md
    assert "| frontier | none | 400 | 342 | 0 | 41 | 17 |" in md
    # the embodiment rows: habitat is the none row
    assert "| habitat | 400 | 0.855 [0.817, 0.886]" in md
    assert "| stretch | 200 | 0.200 [0.150, 0.260] | 0.100 [0.080, 0.120] | - |" in md
    assert (
        rows["xgx", "stretch"]["embodiment"] == "stretch"
        and rows["xgx", "stretch"]["noise"] == "none"
    )


def test_the_issue_check_at_low(runs: Path, tmp_path: Path) -> None:
    check = rr.report(runs, tmp_path / "out")["low_check"]
    assert check["exploit"]["meets_bar"] is True  # 0.904 >= 0.90
    assert check["exploit"]["interval_vs_bar"] == "straddles"  # 0.875 < 0.90
    assert check["exploit_chord8"]["interval_vs_bar"] == "above"  # 0.928 >= 0.90
    rows = {(a, c): rr.Row(a, c, None) for a in rr.AGENTS for c in rr.conditions_of(a)}
    rows["exploit", "low"] = rr.Row("exploit", "low", summary(0.8, (0.7, 0.88), 0.5, 40))
    assert rr.low_check(rows)["exploit"]["interval_vs_bar"] == "below"
    assert rr.low_check(rows)["exploit_chord8"] == {"status": "missing"}


def test_missing_rows_are_listed_not_fatal(runs: Path, tmp_path: Path) -> None:
    table = rr.report(runs, tmp_path / "out")
    missing = table["missing"]
    assert any(m.startswith("xgx low: missing: 3 episodes recorded") for m in missing)
    assert any(m.startswith("xgx none: missing: no ") for m in missing)
    # frontier reads no RGB: its rgb=medium row is its none row, not missing
    rows = {(r["agent"], r["condition"]): r for r in table["rows"]}
    assert rows["frontier", "rgb=medium"]["success"] == 0.855
    assert "reads no RGB" in rows["frontier", "rgb=medium"]["note"]
    assert not any(m.startswith("frontier rgb=medium") for m in missing)
    assert rows["xgx", "rgb=medium"]["note"].startswith("missing")
    md = (tmp_path / "out" / "table.md").read_text()
    assert "## Missing rows" in md and "| low | - | - | - | - | missing: 3 episodes" in md
    # nothing evaluated yet: every row missing, no figure, no crash
    empty = tmp_path / "empty"
    table = rr.report(tmp_path / "nothing", empty)
    rows_in_all = len(rr.AGENTS) * len(rr.CONDITIONS) + 2 * len(rr.LOW_PARTS)
    assert len(table["missing"]) == rows_in_all - len(rr.NO_RGB_AGENTS)
    assert not (empty / "robustness.png").exists()


def test_time_estimate_by_hand(tmp_path: Path) -> None:
    for agent, none_s, high_s, n in (
        ("exploit", 4.8, 9.6, 24),
        ("frontier", 56, 80, 8),
        ("xgx", 8, 16, 8),
    ):
        for cond, seconds in (("none", none_s), ("high", high_s)):
            folder = tmp_path / f"{agent}_{cond}"
            folder.mkdir()
            (folder / "summary.json").write_text(json.dumps({"seconds": seconds, "episodes": n}))
    (tmp_path / "data.json").write_text(json.dumps({"start": 100.0, "end": 160.0}))
    out = rr.estimate(tmp_path, episodes=200, lastmile=500, jobs=2, missing_data=4)
    # exploit: 0.2 s (none) / 0.4 s (high) per start; none, actuation and odometry (medium and
    # low), stretch, d435i at none's cost; low, medium, high, depth (medium and low) at high's
    # (rgb skipped), two variants: 2 x (7 x 0.2 + 5 x 0.4) x 500 / 2 = 1700 s
    assert out["stage_minutes"]["exploit"] == round(1700 / 60, 1)
    # frontier: 7 s / 10 s per episode, no rgb row: (5 x 7 + 4 x 10) x 200 / 2 = 7500 s
    assert out["stage_minutes"]["frontier"] == 125.0
    # xgx reads RGB: rgb=medium counts (at none's cost): (6 x 1 + 4 x 2) x 200 / 2 = 1400 s
    assert out["stage_minutes"]["xgx"] == round(1400 / 60, 1)
    # 60 s for two files of 2 houses: 1500 s a file of 100 houses, 4 files
    assert out["stage_minutes"]["data"] == 100.0


def _words(script: str, name: str) -> list[str]:
    m = re.search(rf'^{name}="([^"]*)"', script, re.M)
    assert m is not None, name
    return m.group(1).split()


def test_the_script_runs_the_rows_the_report_reads() -> None:
    script = (ROOT / "benchmarks/robustness.sh").read_text()
    assert tuple(_words(script, "NOISE_CONDITIONS")) == rr.NOISE_CONDITIONS
    assert tuple(_words(script, "EMBODIMENT_CONDITIONS")) == rr.EMBODIMENTS
    assert tuple(_words(script, "NO_RGB_AGENTS")) == rr.NO_RGB_AGENTS
    assert tuple(_words(script, "LOW_PARTS")) == rr.LOW_PARTS
    for agent in rr.AGENTS:
        assert re.search(rf"^\s*{agent}\) echo ", script, re.M), agent  # agent_args knows it
        assert f"rows {agent}" in script
    assert "runs/eval/robustness_$1_$(slug" in script  # the folders read_row reads
    assert "--resume" in script
