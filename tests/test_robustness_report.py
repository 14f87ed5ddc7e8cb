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
# every agent's noise and embodiment rows, the exploit variants' low parts, the robust XGX's five
ROWS_IN_ALL = 5 * len(rr.CONDITIONS) + 3 * len(rr.LOW_PARTS) + len(rr.XGX_ROBUST_CONDITIONS)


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
    assert len(rows) == ROWS_IN_ALL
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


def test_the_variants_side_by_side(runs: Path, tmp_path: Path) -> None:
    write(runs, "exploit_robust", "low", summary(0.98, (0.964, 0.989), 0.86, 500))
    write(runs, "xgx_robust", "medium", summary(0.8, (0.739, 0.850), 0.4, 200))
    md = rr.report(runs, tmp_path / "out") and (tmp_path / "out" / "table.md").read_text()
    assert "| condition | exploit | exploit_chord8 | exploit_robust |" in md
    assert "| low | 0.904 [0.875, 0.927] | 0.950 [0.928, 0.966] | 0.980 [0.964, 0.989] |" in md
    assert "| medium | - | 0.800 [0.739, 0.850] |" in md  # the shipped agent's row missing
    side = md.split("## The exploit module's variants side by side")[1].split("\n## ")[0]
    assert "| none |" not in side  # rows no variant has are left out
    # the robust XGX has the five depth-noise rows and no embodiment table
    section = md.split("## shipped XGX agent (xgx_cpu.pt) with the robust")[1]
    assert "| depth=medium | - |" in section and "Embodiments" not in section.split("##")[0]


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
    assert len(table["missing"]) == ROWS_IN_ALL - len(rr.NO_RGB_AGENTS)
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
    # (rgb skipped), three variants: 3 x (7 x 0.2 + 5 x 0.4) x 500 / 2 = 2550 s
    assert out["stage_minutes"]["exploit"] == round(2550 / 60, 1)
    # frontier: 7 s / 10 s per episode, no rgb row: (5 x 7 + 4 x 10) x 200 / 2 = 7500 s
    assert out["stage_minutes"]["frontier"] == 125.0
    # xgx reads RGB: rgb=medium counts (at none's cost): (6 x 1 + 4 x 2) x 200 / 2 = 1400 s;
    # and the robust module's none, low, medium, high, depth=medium: (1 + 4 x 2) x 200 / 2 = 900 s
    assert out["stage_minutes"]["xgx"] == round(2300 / 60, 1)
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
    assert tuple(_words(script, "XGX_ROBUST_CONDITIONS")) == rr.XGX_ROBUST_CONDITIONS
    for agent in rr.AGENTS:
        assert re.search(rf"^\s*{agent}\) echo ", script, re.M), agent  # agent_args knows it
        assert f"rows {agent}" in script
    assert "runs/eval/robustness_$1_$(slug" in script  # the folders read_row reads
    assert "--resume" in script


def test_kept_rows_carry_to_a_machine_without_the_evaluations(runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    rr.keep_row(runs, out, "exploit", "low")
    rr.keep_row(runs, out, "frontier", "none")
    first = (out / rr.KEPT).read_text()
    rr.keep_row(runs, out, "exploit", "low")  # again: its line replaced, not added
    assert (out / rr.KEPT).read_text() == first and len(first.splitlines()) == 2
    # a fresh machine: no runs/eval at all; the kept rows fill the table, the rest are missing
    table = rr.report(tmp_path / "fresh_runs", out)
    rows = {(r["agent"], r["condition"]): r for r in table["rows"]}
    assert rows["exploit", "low"]["success"] == 0.904 and rows["exploit", "low"]["episodes"] == 500
    assert rows["frontier", "rgb=medium"]["success"] == 0.855  # the kept none row's numbers
    assert "| low | 500 | 0.904 [0.875, 0.927] |" in (out / "table.md").read_text()
    assert any(m.startswith("exploit none: missing") for m in table["missing"])
    # this machine's evaluation of a row wins over the kept one
    write(tmp_path / "fresh_runs", "exploit", "low", summary(0.91, (0.88, 0.93), 0.8, 500))
    rows = {
        (r["agent"], r["condition"]): r for r in rr.report(tmp_path / "fresh_runs", out)["rows"]
    }
    assert rows["exploit", "low"]["success"] == 0.91


def test_kept_exits_0_only_for_a_kept_row_of_enough_episodes(runs: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    rr.keep_row(runs, out, "exploit", "depth=low")  # 200 episodes

    def kept(agent: str, condition: str, episodes: int) -> int:
        with pytest.raises(SystemExit) as exit_:
            rr.main(["--out", str(out), "--kept", agent, condition, "--episodes", str(episodes)])
        return int(exit_.value.code or 0)

    assert kept("exploit", "depth=low", 200) == 0
    assert kept("exploit", "depth=low", 500) == 1  # fewer episodes than asked: run it on
    assert kept("exploit", "low", 200) == 1


def test_rows_of_another_copy_of_their_episode_file_are_named(runs: Path, tmp_path: Path) -> None:
    data = tmp_path / "val.json.gz"
    data.write_bytes(b"today's file")
    sha = rr.hashlib.sha256(b"today's file").hexdigest()
    write(
        runs,
        "xgx",
        "none",
        summary(0.9, (0.85, 0.94), 0.5, 200, dataset=str(data), dataset_sha256=sha),
    )
    write(
        runs,
        "xgx",
        "medium",
        summary(0.5, (0.43, 0.57), 0.3, 200, dataset=str(data), dataset_sha256="0" * 64),
    )
    write(
        runs,
        "xgx",
        "high",
        summary(0.6, (0.53, 0.67), 0.3, 200, dataset="gone.json.gz", dataset_sha256="1" * 64),
    )  # no file here: nothing to say
    table = rr.report(runs, tmp_path / "out")
    assert table["other_episode_files"] == ["xgx medium"]
    assert "## Rows measured on another copy" in (tmp_path / "out" / "table.md").read_text()


def test_the_script_keeps_each_finished_row_and_skips_kept_ones() -> None:
    script = (ROOT / "benchmarks/robustness.sh").read_text()
    body = script.split("rows() {")[1].split("\n}\n")[0]
    skip, run, keep = (body.index(s) for s in ('kept "$1"', 'ev "$1"', '--keep "$1" "$cond"'))
    assert skip < run < keep  # skip a kept row, else run it and then keep it
    assert '--out "$OUT" --kept "$1" "$2" --episodes "$3"' in script
