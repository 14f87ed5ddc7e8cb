"""`xgx benchmark objectnav`: what it runs on a partly done tree, and the report it writes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from xgx.bench.benchmark import report, stages


def _summary(success: float, n: int = 4) -> dict[str, Any]:
    out: dict[str, Any] = {"episodes": n, "command": "xgx eval ..."}
    for k in ("success", "spl", "soft_spl", "coverage", "scov"):
        out[k] = success if k == "success" else success / 2
        out[f"{k}_ci95"] = [max(0.0, out[k] - 0.1), min(1.0, out[k] + 0.1)]
    return out


def _record_calls(monkeypatch: pytest.MonkeyPatch, success: float = 0.7) -> list[tuple[str, ...]]:
    """Replace `run_stage`: record each argv; an evaluation writes a summary with `success`."""
    calls: list[tuple[str, ...]] = []

    def fake_run(argv: tuple[str, ...], log: Path) -> None:
        calls.append(argv)
        if argv[0] == "eval":
            out = Path(argv[argv.index("--out-dir") + 1])
            out.mkdir(parents=True)
            (out / "summary.json").write_text(json.dumps(_summary(success)))

    monkeypatch.setattr(stages, "run_stage", fake_run)
    return calls


def test_runs_only_what_is_missing_and_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    for s in stages.training_stages():
        if s.name != "IL -> RL (XGX)":
            Path(s.output).parent.mkdir(parents=True, exist_ok=True)
            Path(s.output).write_text("{}")
    Path("runs/train/xgx").mkdir(parents=True)
    Path("runs/train/xgx/latest.pt").write_text("")  # an interrupted run
    for m in stages.methods():
        if m.key != "frontier":
            Path(m.result).parent.mkdir(parents=True, exist_ok=True)
            Path(m.result).write_text(json.dumps(_summary(0.5)))
    calls = _record_calls(monkeypatch)
    stages.run_all(stages.BenchmarkConfig(episodes=7, progress=False))
    assert calls[0] == ("train", "--config", "configs/finetune_xgx.yaml", "--resume")
    assert calls[1][:3] == ("eval", "--agent", "frontier") and "7" in calls[1]
    assert "--trace" in calls[1]
    # the XGX run changes: both its rows are evaluated again
    assert [c[4] for c in calls[2:]] == ["checkpoint=runs/train/xgx/latest.pt"] * 2
    frontier = next(m for m in stages.methods() if m.key == "frontier")
    assert json.loads(Path(frontier.result).read_text())["success"] == 0.7


def test_report_fills_the_tables_and_marks_missing_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("configs").mkdir()
    Path("configs/scratch_ppo.yaml").write_text("total_frames: 384000\n")  # no run: as configured
    by_key = {m.key: m for m in stages.methods()}
    for key, success in (("xgx", 0.75), ("il_rl", 0.5)):
        m = by_key[key]
        Path(m.result).parent.mkdir(parents=True, exist_ok=True)
        Path(m.result).write_text(json.dumps(_summary(success)))
        Path(m.out_dir).mkdir(parents=True)
        records = [
            {"success": 1.0, "num_steps": 30},
            {"success": 0.0, "num_steps": 500, "called_stop": False, "gt_goal_seen": False},
        ]
        Path(m.out_dir, "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    written = report.write_report(stages.BenchmarkConfig(out_dir="bench", progress=False))
    md = Path("bench/benchmark.md").read_text()
    assert "| XGX (decomposition + guidance) | ground truth | " in md
    assert "75.0 [65.0, 85.0]" in md  # success in percent with its interval
    assert (
        "| RL only (PPO from scratch) | none (no exploit module) | 384k RL frames (configured) | - |"
        in md
    )
    assert written["methods"]["xgx"]["failures"] == {"timeout": 1}
    assert "| timeout | 1 | 1 |" in md
    assert Path("bench/bars.png").stat().st_size > 0
    assert Path("bench/failures.png").stat().st_size > 0


def test_only_evaluates_the_named_methods(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    calls = _record_calls(monkeypatch)
    stages.run_all(stages.BenchmarkConfig(only=["frontier"], progress=False))
    assert [c[:3] for c in calls] == [("eval", "--agent", "frontier")]


def test_replays_pick_a_success_then_one_failure_per_class() -> None:
    records = [
        {"success": 0.0, "num_steps": 500, "called_stop": False, "gt_goal_seen": False},
        {"success": 1.0},
        {"success": 0.0, "num_steps": 3, "called_stop": True},
        {"success": 0.0, "num_steps": 500, "called_stop": False, "gt_goal_seen": False},
    ]
    assert report.pick_replays(records, 3) == [1, 0, 2]


def test_a_run_short_of_its_budget_is_continued_and_re_evaluated(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("configs").mkdir()
    for name in ("scratch_ppo", "finetune_ppo", "finetune_xgx"):
        Path(f"configs/{name}.yaml").write_text("total_frames: 1000\n")
    for s in stages.training_stages():
        Path(s.output).parent.mkdir(parents=True, exist_ok=True)
        frames = 500 if s.name == "RL from scratch" else 1000
        Path(s.output).write_text(json.dumps({"frames": frames}))
        if s.resume_if:
            Path(s.resume_if).write_text("")
    for m in stages.methods():
        Path(m.result).parent.mkdir(parents=True, exist_ok=True)
        Path(m.result).write_text(json.dumps(_summary(0.5)))
    calls = _record_calls(monkeypatch, success=0.1)
    stages.run_all(stages.BenchmarkConfig(progress=False))
    assert calls[0] == ("train", "--config", "configs/scratch_ppo.yaml", "--resume")
    evals = [c for c in calls if c[0] == "eval"]
    assert len(calls) == 2 and "checkpoint=runs/train/scratch/latest.pt" in evals[0]


def test_ordering_against_the_paper_by_hand() -> None:
    """Each paper ordering: held with intervals apart, held within overlapping intervals,
    reversed, or not evaluated."""

    def s(success: float, lo: float, hi: float) -> dict[str, Any]:
        return {"success": success, "success_ci95": [lo, hi]}

    res = {
        "rl_scratch": s(0.0, 0.0, 0.01),
        "il": s(0.5, 0.45, 0.55),  # apart from rl_scratch: holds
        "il_rl": s(0.4, 0.35, 0.44),  # below il, apart: reversed
        "xgx_seg": s(0.42, 0.37, 0.47),  # above il_rl, overlapping
    }
    lines = report.ordering_lines(res)
    assert len(lines) == len(report.PAPER_ORDER)
    assert lines[0].endswith("ours 0.0 vs 50.0: holds")
    assert lines[1].endswith("ours 50.0 vs 40.0: **reversed**")
    assert lines[3].endswith("ours 40.0 vs 42.0: holds (95% intervals overlap)")
    assert lines[2].endswith("ours: not evaluated")  # frontier missing


def test_budgets_come_from_the_runs_then_their_records(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The training column: each run's summary; without the run folder, the IL summary
    committed under results/ ("recorded") and the RL config ("configured"); else "unknown"."""
    monkeypatch.chdir(tmp_path)
    assert stages.il_demonstrations() == "IL: demonstrations unknown (no run summary)"
    assert stages.rl_frames(stages.XGX_RUN) == "RL frames unknown (no run summary or config)"
    recorded = Path(stages.IL_SUMMARY_RECORDED)
    recorded.parent.mkdir(parents=True)
    recorded.write_text(json.dumps({"train_episodes": 2019}))
    Path("configs").mkdir()
    Path("configs/finetune_xgx.yaml").write_text("total_frames: 384000\n")
    assert stages.il_demonstrations() == "IL: 2,019 demonstrations (recorded)"
    assert stages.rl_frames(stages.XGX_RUN) == "384k RL frames (configured)"
    Path("configs/finetune_xgx.yaml").write_text("schedule:\n  total_frames: 512000\n")
    assert stages.rl_frames(stages.XGX_RUN) == "512k RL frames (configured)"  # grouped config
    Path(stages.IL_RUN).mkdir(parents=True)
    Path(stages.IL_RUN, "summary.json").write_text(json.dumps({"train_episodes": 1918}))
    Path(stages.XGX_RUN).mkdir(parents=True)
    Path(stages.XGX_RUN, "summary.json").write_text(json.dumps({"frames": 67_000}))
    assert stages.il_demonstrations() == "IL: 1,918 demonstrations"
    assert stages.rl_frames(stages.XGX_RUN) == "67k RL frames"
    xgx = next(m for m in stages.methods() if m.key == "xgx")
    assert xgx.frames == "IL: 1,918 demonstrations + 67k RL frames"


def test_the_cli_entry_resolves() -> None:
    """`xgx benchmark objectnav` -> the package's `main` (src/xgx/cli.py's table)."""
    import importlib

    from xgx.cli import COMMANDS

    module, function, _ = COMMANDS[("benchmark", "objectnav")]
    assert callable(getattr(importlib.import_module(module), function))
