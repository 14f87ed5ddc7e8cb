"""`xgx benchmark objectnav`: what it runs on a partly done tree, and the report it writes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from xgx.bench.benchmark import report, stages
from xgx.utils.hashing import file_sha256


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


def _finished(name: str, frames: int = 1_536_000, finished: bool = True) -> None:
    """A scaled run's committed train.json (and a checkpoint file), as `stop_owner.sh scale`."""
    record = Path(stages.scale_record(name))
    record.parent.mkdir(parents=True, exist_ok=True)
    summary = {"frames": frames, "total_frames": 1_536_000, "finished": finished}
    record.write_text(json.dumps(summary))
    Path(stages.scale_checkpoint(name)).write_text(f"weights after {frames} frames")


def test_report_fills_the_tables_and_marks_missing_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("configs").mkdir()
    Path("configs/scratch_ppo.yaml").write_text("total_frames: 384000\n")  # no run: as configured
    _finished("xgx_exploit_behaviour_s0")
    _finished("ppo_explorer_s0")
    by_key = {m.key: m for m in stages.methods()}
    for key, success in (("scale_c", 0.75), ("scale_a", 0.5), ("xgx", 0.3)):
        m = by_key[key]
        Path(m.result).parent.mkdir(parents=True, exist_ok=True)
        Path(m.result).write_text(json.dumps(_summary(success)))
        Path(m.out_dir).mkdir(parents=True)
        records = [
            {"success": 1.0, "num_steps": 30},
            {"success": 0.0, "num_steps": 500, "called_stop": False, "gt_goal_seen": False},
        ]
        Path(m.out_dir, "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    frontier = by_key["frontier_default"]  # a shared row without its folder: its summary's classes
    Path(frontier.result).write_text(json.dumps({**_summary(0.8), "failures": {"timeout": 3}}))
    written = report.write_report(stages.BenchmarkConfig(out_dir="bench", progress=False))
    md = Path("bench/benchmark.md").read_text()
    tables, rest = md.split("## Missing rows")
    main, earlier = tables.split(f"## {report.EARLIER_TITLE}")
    main_failures, earlier_failures = rest.split("## Failures")[1].split("Earlier rows:")
    assert "| XGX (decomposition + guidance) | ground truth | " in main
    assert "75.0 [65.0, 85.0]" in main  # success in percent with its interval
    assert "30.0 [20.0, 40.0]" not in main and "30.0 [20.0, 40.0]" in earlier
    assert (
        "| RL only (PPO from scratch) | none (no exploit module) | 384k RL frames (configured) | - |"
        in main
    )
    # the paper's orderings on the main rows (XGX: row (c)), then on the earlier rows
    assert (
        "- XGX < XGX with ground-truth semantics: paper 72.9 < 73.5; ours: not evaluated " in rest
    )
    assert "(missing rows: `scale_c_seg`)" in rest
    assert "- `scale_c_paper` (XGX as the paper has it" in rest
    assert "xgx_explorer_executed_s0/train.json missing" in rest
    assert written["methods"]["scale_c"]["failures"] == {"timeout": 1}
    assert written["methods"]["frontier_default"]["failures"] == {"timeout": 3}
    assert "| timeout | 1 | 3 | 1 |" in main_failures  # scale_a, frontier_default, scale_c
    assert "| failure class | xgx |" in earlier_failures
    assert written["missing"]["il"].startswith("not evaluated yet (no ")
    assert written["rows"]["earlier"] == list(stages.EARLIER)
    assert Path("bench/bars.png").stat().st_size > 0
    assert Path("bench/failures.png").stat().st_size > 0


def test_the_report_without_any_result(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every row missing: the tables, orderings and failure sections are still written."""
    monkeypatch.chdir(tmp_path)
    written = report.write_report(stages.BenchmarkConfig(out_dir="bench", progress=False))
    md = Path("bench/benchmark.md").read_text()
    assert written["methods"] == {}
    assert set(written["missing"]) == {m.key for m in stages.methods()}
    assert md.count("ours: not evaluated (missing rows: ") == 2 * len(report.PAPER_ORDER)
    assert md.count("No row here has its failure classes.") == 2
    assert Path("bench/bars.png").exists() and not Path("bench/failures.png").exists()


def test_only_evaluates_the_named_methods(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    calls = _record_calls(monkeypatch)
    stages.run_all(stages.BenchmarkConfig(only=["frontier"], progress=False))
    assert [call[:3] for call in calls] == [("eval", "--agent", "frontier")]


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
    reversed, or not evaluated; on the main rows (XGX: row (c)) and on the earlier ones."""

    def s(success: float, lo: float, hi: float) -> dict[str, Any]:
        return {"success": success, "success_ci95": [lo, hi]}

    res = {
        "rl_scratch": s(0.0, 0.0, 0.01),
        "il": s(0.5, 0.45, 0.55),  # apart from rl_scratch: holds
        "scale_a": s(0.4, 0.35, 0.44),  # below il, apart: reversed
        "scale_c_seg": s(0.42, 0.37, 0.47),  # above scale_a, overlapping
    }
    missing = {"frontier_default": "not evaluated yet (no x.json)"}
    lines = report.ordering_lines(res, stages.MAIN, missing)
    assert len(lines) == len(report.PAPER_ORDER)
    assert lines[0].endswith("ours 0.0 vs 50.0: holds")
    assert lines[1].endswith("ours 50.0 vs 40.0: **reversed**")
    assert lines[3].endswith("ours 40.0 vs 42.0: holds (95% intervals overlap)")
    assert lines[2].endswith("ours: not evaluated (missing rows: `frontier_default`)")
    earlier = {"il": res["il"], "il_rl": res["scale_a"]}
    assert report.ordering_lines(earlier, report.EARLIER_ROWS)[1].endswith("**reversed**")
    assert report.ordering_lines(earlier, report.EARLIER_ROWS)[0].endswith("not evaluated")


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
    # a scaled run: its train.json, else its config; the IL start's summary for the IL part
    assert stages.scaled_frames("ppo_explorer_s0") == "RL frames unknown (no train.json or config)"
    Path(stages.SCALE_CONFIG).write_text("schedule:\n  total_frames: 1536000\n")
    assert stages.scaled_frames("ppo_explorer_s0") == "1,536k RL frames (configured)"
    _finished("ppo_explorer_s0", frames=1_536_000)
    Path(stages.IL_START_SUMMARY).write_text(json.dumps({"train_episodes": 1894}))
    scale_a = next(m for m in stages.methods() if m.key == "scale_a")
    assert scale_a.frames == "IL: 1,894 demonstrations + 1,536k RL frames"


def test_main_rows_take_the_default_rules_and_earlier_rows_the_papers() -> None:
    """The earlier rows as they were (keys, result files, `exploit_rules=paper`); the main rows
    the study's agents with the module's default rules by name (`exploit_rules=clear_line`: the
    study's clear-line evaluations) and each agent's default hand-over."""
    by_key = {m.key: m for m in stages.methods()}
    assert list(by_key)[: len(stages.EARLIER)] == list(stages.EARLIER)
    assert set(stages.MAIN.values()) <= set(by_key)
    finetune = "results/objectnav/finetune/eval_"
    earlier = {
        "rl_scratch": "results/objectnav/benchmark/eval_rl_scratch.json",
        "il": f"{finetune}il_alone.json",
        "il_rl": f"{finetune}a_ppo.json",
        "frontier": "results/objectnav/benchmark/eval_frontier.json",
        "il_decomp": f"{finetune}il_exploit.json",
        "il_rl_decomp_seg": "results/objectnav/benchmark/eval_il_rl_decomp_seg.json",
        "il_rl_decomp": f"{finetune}b_ppo_exploit.json",
        "xgx_seg": "results/objectnav/benchmark/eval_xgx_seg.json",
        "xgx": f"{finetune}c_xgx.json",
    }
    assert {k: by_key[k].result for k in stages.EARLIER} == earlier
    for key in stages.EARLIER:  # without an exploit module the rules do not matter
        expected = None if by_key[key].option("exploit") == "false" else "paper"
        assert by_key[key].exploit_rules == expected, key
    assert by_key["xgx"].agent_args == (
        "--agent",
        "policy",
        "--agent-option",
        "checkpoint=runs/train/xgx/latest.pt",
        "exploit=true",
        "exploit_rules=paper",
    )
    new = [k for k in stages.MAIN.values() if k not in stages.EARLIER]
    assert all(by_key[k].exploit_rules == "clear_line" for k in new if k != "scale_a")
    so = "results/objectnav/stop_owner"
    assert by_key["frontier_default"].agent_args == (
        "--agent",
        "frontier",
        "--agent-option",
        "exploit_rules=clear_line",
    )
    assert by_key["frontier_default"].result == f"{so}/eval_frontier_clear_line.json"
    assert by_key["frontier_default"].out_dir == "runs/eval/stop_owner_val400_frontier_clear_line"
    assert by_key["il_decomp_default"].agent_args[3:] == (
        f"checkpoint={so}/il_explorer.pt",
        "exploit=true",
        "stop_owner=exploit",
        "convert_stop=true",
        "handover=frontier",
        "exploit_rules=clear_line",
    )
    assert by_key["il_decomp_default"].result == (
        f"{so}/eval_il_explorer_as_exploit_handover_frontier_clear_line.json"
    )
    scaled = {  # key: (run, result under stop_owner/ or benchmark/, exploit module)
        "scale_a": ("ppo_explorer_s0", f"{so}/eval_scale_ppo_explorer_s0_noexploit.json", False),
        "scale_b": ("ppo_explorer_s0", f"{so}/eval_scale_ppo_explorer_s0_clear_line.json", True),
        "scale_c": (
            "xgx_exploit_behaviour_s0",
            f"{so}/eval_scale_xgx_exploit_behaviour_s0_clear_line.json",
            True,
        ),
        "scale_c_paper": (
            "xgx_explorer_executed_s0",
            f"{so}/eval_scale_xgx_explorer_executed_s0_clear_line.json",
            True,
        ),
        "scale_b_seg": (
            "ppo_explorer_s0",
            "results/objectnav/benchmark/eval_scale_b_seg.json",
            True,
        ),
        "scale_c_seg": (
            "xgx_exploit_behaviour_s0",
            "results/objectnav/benchmark/eval_scale_c_seg.json",
            True,
        ),
    }
    for key, (run, result, exploit) in scaled.items():
        m = by_key[key]
        assert m.result == result and m.trained_by == f"{so}/scale/{run}/train.json", key
        assert m.option("checkpoint") == f"{so}/scale/{run}/latest.pt"
        assert m.option("exploit") == ("true" if exploit else "false")
        assert m.option("handover") is None  # the one the checkpoint records
        if m.result.startswith(so):  # shared with benchmarks/stop_owner.sh eval-scale NAME
            assert m.out_dir == "runs/eval/stop_owner_val400_" + Path(result).stem[5:]
    assert by_key["scale_a"].exploit_rules is None
    # the main rows run the segmenter as the agent does by default (goal evidence, the
    # checkpoint's operating point); the earlier rows as they were measured, before goal
    # evidence existed: each frame's strictest masks, of the first segmenter
    assert by_key["scale_c_seg"].agent_args[-2:] == (
        "exploit_rules=clear_line",
        f"segmenter={stages.SEGMENTER}",
    )
    assert by_key["xgx_seg"].agent_args[-4:] == (
        f"segmenter={stages.SEGMENTER_V1}",
        "threshold=0.9",
        "min_component_pixels=32",
        "goal_evidence=false",
    )


def test_an_unfinished_scaled_run_is_missing_and_never_evaluated(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A scaled run's rows wait for its train.json to say `finished: true`: reported missing
    with the frames done, never evaluated (not even named by --only), also where an evaluation
    of an earlier piece exists; finished, its rows are evaluated and report its frames."""
    monkeypatch.chdir(tmp_path)
    for s in stages.training_stages():
        Path(s.output).parent.mkdir(parents=True, exist_ok=True)
        Path(s.output).write_text("{}")
    for m in stages.methods():
        if m.trained_by is None:
            Path(m.result).parent.mkdir(parents=True, exist_ok=True)
            Path(m.result).write_text(json.dumps(_summary(0.5)))
    _finished("xgx_exploit_behaviour_s0", frames=230_400, finished=False)
    Path(stages.IL_START_SUMMARY).write_text(json.dumps({"train_episodes": 1234}))
    scale_c = {m.key: m for m in stages.methods()}["scale_c"]
    piece = file_sha256(stages.scale_checkpoint("xgx_exploit_behaviour_s0"))
    # `stop_owner.sh eval-scale` run on the piece's checkpoint
    Path(scale_c.result).write_text(json.dumps({**_summary(0.9), "checkpoint_sha256": piece}))
    calls = _record_calls(monkeypatch)
    stages.run_all(stages.BenchmarkConfig(progress=False))
    stages.run_all(stages.BenchmarkConfig(only=["scale_c", "scale_c_seg"], progress=False))
    assert calls == []
    written = report.write_report(stages.BenchmarkConfig(out_dir="bench", progress=False))
    assert "scale_c" not in written["methods"]
    reason = "training unfinished: 230,400 of 1,536,000 frames"
    assert written["missing"]["scale_c"] == written["missing"]["scale_c_seg"] == reason
    assert (
        f"- `scale_c` (XGX (decomposition + guidance), ground truth): {reason}"
        in Path("bench/benchmark.md").read_text()
    )
    assert scale_c.frames == "IL: 1,234 demonstrations + 230k of 1,536k RL frames (unfinished)"
    assert written["missing"]["scale_a"] == (
        "training unfinished: results/objectnav/stop_owner/scale/ppo_explorer_s0/train.json missing"
    )
    # an empty train.json (a piece being written): unfinished too
    Path(stages.scale_record("xgx_exploit_behaviour_s0")).write_text("")
    stages.run_all(stages.BenchmarkConfig(progress=False))
    assert calls == []
    _finished("xgx_exploit_behaviour_s0", frames=1_536_512)
    stages.run_all(stages.BenchmarkConfig(progress=False))
    # both rows of the finished checkpoint: the piece's evaluation is of another one
    ckpt = f"checkpoint={stages.scale_checkpoint('xgx_exploit_behaviour_s0')}"
    assert [call[4] for call in calls] == [ckpt, ckpt]
    assert "segmenter=" in " ".join(calls[0]) and "segmenter=" not in " ".join(calls[1])
    by_key = {m.key: m for m in stages.methods()}
    assert by_key["scale_c"].frames == "IL: 1,234 demonstrations + 1,537k RL frames"
    assert stages.result_problem(by_key["scale_c"]) is None


def test_an_evaluation_of_another_checkpoint_is_made_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A scaled row's result that records another checkpoint's hash than the committed one (an
    earlier piece's) is not reported and is evaluated again; one with other exploit rules too."""
    monkeypatch.chdir(tmp_path)
    _finished("xgx_exploit_behaviour_s0")
    by_key = {m.key: m for m in stages.methods()}
    c, frontier = by_key["scale_c"], by_key["frontier_default"]
    Path(c.result).write_text(json.dumps({**_summary(0.5), "checkpoint_sha256": "0" * 64}))
    problem = stages.result_problem(c)
    assert problem is not None and "another checkpoint" in problem
    Path(frontier.result).write_text(json.dumps({**_summary(0.5), "exploit_rules": "paper"}))
    problem = stages.result_problem(frontier)
    assert problem is not None and "exploit_rules=paper" in problem
    calls = _record_calls(monkeypatch)
    stages.run_all(stages.BenchmarkConfig(only=["scale_c", "frontier_default"], progress=False))
    assert [call[:3] for call in calls] == [
        ("eval", "--agent", "frontier"),
        ("eval", "--agent", "policy"),
    ]
    assert stages.result_problem(c) is None  # the fake evaluation records no hash


def test_a_learned_segmenter_row_of_another_segmenter_is_made_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A re-exported segmenter keeps its path: a learned-segmenter row whose result records
    another segmenter hash is evaluated again; one with today's hash is current, and so is one
    made before the record (as a row without a checkpoint hash). Rows with ground truth do not
    look at it."""
    monkeypatch.chdir(tmp_path)
    _finished("xgx_exploit_behaviour_s0")
    Path(stages.SEGMENTER).parent.mkdir(parents=True, exist_ok=True)
    Path(stages.SEGMENTER).write_bytes(b"new weights")
    by_key = {m.key: m for m in stages.methods()}
    seg, gt = by_key["scale_c_seg"], by_key["scale_c"]
    ckpt = file_sha256(stages.scale_checkpoint("xgx_exploit_behaviour_s0"))
    base = {**_summary(0.5), "checkpoint_sha256": ckpt}
    Path(gt.result).parent.mkdir(parents=True, exist_ok=True)
    Path(gt.result).write_text(json.dumps(base))
    assert stages.result_problem(gt) is None
    Path(seg.result).parent.mkdir(parents=True, exist_ok=True)
    Path(seg.result).write_text(json.dumps(base))
    assert stages.result_problem(seg) is None  # made before the record
    Path(seg.result).write_text(json.dumps({**base, "segmenter_sha256": "0" * 64}))
    problem = stages.result_problem(seg)
    assert problem is not None and "segmenter_sha256" in problem
    calls = _record_calls(monkeypatch)
    cfg = stages.BenchmarkConfig(only=["scale_c", "scale_c_seg"], jobs=2, progress=False)
    stages.run_all(cfg)
    assert len(calls) == 1 and f"segmenter={stages.SEGMENTER}" in calls[0]
    assert calls[0][calls[0].index("--jobs") + 1] == "2"  # the benchmark's --jobs reaches it
    Path(seg.result).write_text(
        json.dumps({**base, "segmenter_sha256": file_sha256(stages.SEGMENTER)})
    )
    assert stages.result_problem(seg) is None


def test_the_cli_entry_resolves() -> None:
    """`xgx benchmark objectnav` -> the package's `main` (src/xgx/cli.py's table)."""
    import importlib

    from xgx.cli import COMMANDS

    module, function, _ = COMMANDS[("benchmark", "objectnav")]
    assert callable(getattr(importlib.import_module(module), function))
