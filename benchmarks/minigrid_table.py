"""Collect the MiniGrid benchmark runs into results/: table.md, summary.json, curves, plots.

Reads every OUT/{env}__{algo}__{seed}/ written by `xgx minigrid` (result.json + curve.csv).
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path
from typing import Any

from xgx.eval.minigrid_report import plot_returns, summarise

TASKS = {"empty": "Empty-16x16", "fourrooms": "FourRooms", "lava": "LavaCrossingS9N1"}
THRESHOLD = 0.9
"""training return whose first crossing is reported (frames to reach it)"""
AT_FRAMES = 500_000
"""frames at which the training return is compared (the paper's budget)"""


def load_runs(runs: Path) -> dict[str, list[dict[str, Any]]]:
    by_env: dict[str, list[dict[str, Any]]] = {}
    for result_file in sorted(runs.glob("*__*__*/result.json")):
        result = json.loads(result_file.read_text())
        with (result_file.parent / "curve.csv").open() as f:
            result["curve"] = [
                {k: float(v) for k, v in row.items() if v != ""} for row in csv.DictReader(f)
            ]
        by_env.setdefault(result["env"], []).append(result)
    return by_env


def fmt(stat: dict[str, float] | None, digits: int = 3) -> str:
    if stat is None or stat["mean"] != stat["mean"]:
        return "-"
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def frames_cell(values: list[int | None], budget: float) -> str:
    shown = ", ".join(
        "never" if v is None else f"{v / 1000:.0f}k ({100 * v / budget:.0f}%)" for v in values
    )
    return shown


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=Path, default=Path("runs/minigrid_bench"))
    parser.add_argument("--out", type=Path, default=Path("results/minigrid"))
    parser.add_argument("--command", default="benchmarks/minigrid.sh")
    args = parser.parse_args()
    by_env = load_runs(args.runs)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "curves").mkdir(exist_ok=True)
    summaries: dict[str, Any] = {}
    episodes = sorted(
        {r["eval"]["policy"]["episodes"] for rs in by_env.values() for r in rs if "eval" in r}
    )
    lines = [
        "# MiniGrid: PPO vs XGX",
        "",
        f"Produced by `{args.command}` (then `benchmarks/minigrid_table.py`). "
        f"Mean ± std over seeds. Eval: {'/'.join(map(str, episodes))} episodes per seed and mode "
        "on layouts unseen in training, "
        "actions sampled from the policy. Training return: mean of the last 100 finished training "
        "episodes.",
        "",
        "| task | algo | seeds | frames | train return (end) | eval policy + exploit | eval policy alone "
        f"| frames to {THRESHOLD} (train) | train return at {AT_FRAMES // 1000}k "
        "| approx_kl (all) | clipfrac (all) "
        "| explorer-step approx_kl | teacher-step approx_kl | teacher clipfrac | teacher frac "
        "| entropy (end) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env in sorted(by_env, key=lambda e: list(TASKS).index(e) if e in TASKS else 99):
        results = by_env[env]
        summary = summarise(results, threshold=THRESHOLD, at_frames=AT_FRAMES)
        summaries[env] = summary
        for r in results:
            shutil.copyfile(
                args.runs / r["name"] / "curve.csv", args.out / "curves" / f"{r['name']}.csv"
            )
        plot_returns(results, args.out / f"return_{env}.png", title=TASKS.get(env, env))
        for algo, s in summary["algos"].items():
            budget = max(s["frames"])
            lines.append(
                f"| {TASKS.get(env, env)} | {algo.upper()} | {len(s['seeds'])} | {budget} "
                f"| {fmt(s['train_return_final'])} | {fmt(s.get('eval_policy+exploit'))} "
                f"| {fmt(s.get('eval_policy'))} | {frames_cell(s[f'frames_to_{THRESHOLD}'], budget)} "
                f"| {fmt(s[f'train_return_at_{AT_FRAMES}'])} | {fmt(s['approx_kl'], 4)} | {fmt(s['clipfrac'])} "
                f"| {fmt(s['explore_approx_kl'], 4)} | {fmt(s['teacher_approx_kl'], 4)} "
                f"| {fmt(s['teacher_clipfrac'])} "
                f"| {fmt(s['teacher_fraction'])} | {fmt(s['entropy_final'])} |"
            )
    (args.out / "summary.json").write_text(
        json.dumps({"command": args.command, "tasks": summaries}, indent=2)
    )
    (args.out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
