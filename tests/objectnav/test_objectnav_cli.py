"""Tiny end-to-end runs of the ObjectNav commands through the `xgx` dispatcher."""

from __future__ import annotations

import json

from xgx.cli import main


def test_eval_json_and_records(small_dataset: str, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "eval"
    args = ["eval", "--agent", "shortest_path", "--dataset", small_dataset, "--episodes", "4"]
    assert main([*args, "--camera", "128", "--json", "--no-progress", "--out-dir", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["episodes"] == 4 and summary["success"] == 1.0 and summary["spl"] > 0.85
    assert (
        summary["dataset"] == small_dataset
        and summary["seed"] == 0
        and len(summary["dataset_sha256"]) == 64
    )
    assert summary["scov"] == 1.0  # the oracle against itself
    lo, hi = summary["spl_ci95"]
    assert lo <= summary["spl"] <= hi
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(records) == 4 and all(r["coverage"] == r["oracle_coverage"] for r in records)


def test_eval_random_agent_fails_mostly(small_dataset: str, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    args = [
        "eval",
        "--agent",
        "random",
        "--dataset",
        small_dataset,
        "--episodes",
        "2",
        "--camera",
        "128",
    ]
    assert (
        main(
            [
                *args,
                "--agent-option",
                "p_stop=0.2",
                "--json",
                "--no-progress",
                "--out-dir",
                str(tmp_path),
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["agent_options"] == {"p_stop": 0.2, "seed": 0}
    assert summary["spl"] < 0.5


def test_view_writes_png_and_video(small_dataset: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    png = tmp_path / "ep.png"
    assert (
        main(
            [
                "objectnav",
                "view",
                "--dataset",
                small_dataset,
                "--episode",
                "1",
                "--camera",
                "128",
                "--video",
                "--out",
                str(png),
            ]
        )
        == 0
    )
    assert png.stat().st_size > 10_000
    assert png.with_suffix(".mp4").stat().st_size > 1_000


def test_bench_env_reports_rates(capsys) -> None:  # type: ignore[no-untyped-def]
    assert (
        main(["bench", "env", "--resolution", "128", "--steps", "60", "--houses", "1", "--json"])
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert result["steps_per_s"] > 0 and result["render_steps_per_s"] > 0
    assert result["house_build_s"]["total_max"] < 2.0
    assert result["command"].startswith("xgx bench env") and len(result["load_average_before"]) == 3
