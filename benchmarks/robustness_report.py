"""The robustness report (issue 19 item 3), from the evaluations of benchmarks/robustness.sh.

Usage:
    python benchmarks/robustness_report.py --runs runs/eval --out results/objectnav/robustness
    python benchmarks/robustness_report.py --estimate runs/eval/robustness_estimate \
        --episodes 200 --lastmile 500 --jobs 2 [--missing-data 4]

The first form reads RUNS/robustness_AGENT_CONDITION/summary.json (`xgx eval` summaries) for
every row of `AGENTS` x `CONDITIONS` (and the exploit module's `LOW_PARTS`), or where RUNS lacks
a row the one kept in OUT/rows.jsonl, and writes table.md, table.json and robustness.png into OUT:
success and SPL with their 95% intervals as `xgx eval` computed them (Wilson for success,
normal approximation for SPL: `xgx.task.metrics`), the change of success from the agent's `none`
row, failure-class counts (`xgx.eval.failures`), and the issue's check of the exploit module at
`low` (>= 0.90 last-mile success). A row without a summary is listed as missing, with the
episodes recorded so far if its folder exists. The second form turns the timed samples of
`benchmarks/robustness.sh estimate` into the wall time of each stage.

    python benchmarks/robustness_report.py --keep AGENT CONDITION [--runs ..] [--out ..]
    python benchmarks/robustness_report.py --kept AGENT CONDITION --episodes N [--out ..]

OUT/rows.jsonl keeps each finished row (one line per agent and condition, the fields of
table.json's rows), committed with the table, so that rows measured on one machine carry to the
next: runs/ does not survive a session. `--keep` copies a finished row's summary into it (the
script does after each row); `--kept` exits 0 when a row of at least N episodes is kept there
(the script then skips it).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

AGENTS = {
    "exploit": "exploit module, last-mile starts (the module's defaults)",
    "exploit_chord8": "exploit module, last-mile starts, axes_chord_samples=8",
    "exploit_robust": "exploit module, last-mile starts, robust (axes_chord_samples=8 "
    "goal_erode_px=1)",
    "frontier": "frontier exploration, whole episodes",
    "xgx": "shipped XGX agent (xgx_cpu.pt), whole episodes",
    "xgx_robust": "shipped XGX agent (xgx_cpu.pt) with the robust exploit module, whole episodes",
}
"""row groups: the agent keys of benchmarks/robustness.sh and what each is"""
LASTMILE_AGENTS = ("exploit", "exploit_chord8", "exploit_robust")
NO_RGB_AGENTS = ("exploit", "exploit_chord8", "exploit_robust", "frontier")
"""agents on ground-truth semantics that read no RGB: their rgb=medium row is their none row
(each noise component draws from its own stream, docs/noise.md), so the script skips it"""
NOISE_CONDITIONS = (
    "none",
    "low",
    "medium",
    "high",
    "depth=medium",
    "rgb=medium",
    "actuation=medium",
    "odometry=medium",
)
EMBODIMENTS = ("stretch", "d435i")
"""embodiments other than habitat, each without noise (habitat's row is `none`)"""
CONDITIONS = NOISE_CONDITIONS + EMBODIMENTS
LOW_PARTS = ("depth=low", "actuation=low", "odometry=low")
"""the exploit module's extra rows: `low` one component at a time (rgb: it reads none)"""
XGX_ROBUST_CONDITIONS = ("none", "low", "medium", "high", "depth=medium")
"""the robust module's XGX rows: where depth noise is (what the module's options change)"""
VARIANTS = {
    "exploit": ("exploit", "exploit_chord8", "exploit_robust"),
    "xgx": ("xgx", "xgx_robust"),
}
"""side-by-side success of each agent's exploit-module variants (the comparison tables)"""
NOT_RUN = "not run"
LOW_BAR = 0.90
"""the issue's bar: the exploit module keeps this last-mile success at `low`"""


@dataclass
class Row:
    agent: str
    condition: str
    summary: dict[str, Any] | None
    note: str = ""
    """why there are no numbers of its own (missing, or another row's numbers)"""

    @property
    def noise(self) -> str:
        return "none" if self.condition in EMBODIMENTS else self.condition

    @property
    def embodiment(self) -> str:
        return self.condition if self.condition in EMBODIMENTS else "habitat"


def conditions_of(agent: str) -> tuple[str, ...]:
    if agent == "xgx_robust":
        return XGX_ROBUST_CONDITIONS
    return CONDITIONS + LOW_PARTS if agent in LASTMILE_AGENTS else CONDITIONS


def slug(condition: str) -> str:
    return condition.replace("=", "_")


def row_dir(runs: Path, agent: str, condition: str) -> Path:
    return runs / f"robustness_{agent}_{slug(condition)}"


KEEP = (
    "episodes",
    "success",
    "success_ci95",
    "spl",
    "spl_ci95",
    "failures",
    "noise",
    "embodiment",
    "dataset",
    "dataset_sha256",
    "checkpoint_sha256",
    "seed",
    "camera",
    "out_dir",
    "command",
)
"""the fields of an `xgx eval` summary that table.json and rows.jsonl keep of each row"""
KEPT = "rows.jsonl"


def read_kept(out: Path) -> dict[tuple[str, str], dict[str, Any]]:
    """OUT/rows.jsonl: (agent, condition) -> the kept row's summary fields."""
    path = out / KEPT
    if not path.exists():
        return {}
    kept = {}
    for line in path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            kept[r["agent"], r["condition"]] = {k: r[k] for k in KEEP if k in r}
    return kept


def keep_row(runs: Path, out: Path, agent: str, condition: str) -> None:
    """Copy the finished row's summary into OUT/rows.jsonl, replacing its earlier line."""
    summary = json.loads((row_dir(runs, agent, condition) / "summary.json").read_text())
    kept = read_kept(out)
    kept[agent, condition] = {k: summary[k] for k in KEEP if k in summary}
    out.mkdir(parents=True, exist_ok=True)
    lines = [json.dumps({"agent": a, "condition": c, **s}) for (a, c), s in kept.items()]
    tmp = out / (KEPT + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(out / KEPT)


def read_row(
    runs: Path, agent: str, condition: str, kept: dict[tuple[str, str], dict[str, Any]]
) -> Row:
    """The row's summary (this machine's evaluation, else the kept one), or the note of why
    there is none."""
    if condition == "rgb=medium" and agent in NO_RGB_AGENTS:
        none = read_row(runs, agent, "none", kept)
        return Row(
            agent, condition, none.summary, f"{NOT_RUN}: reads no RGB, the none row's numbers"
        )
    folder = row_dir(runs, agent, condition)
    summary_path = folder / "summary.json"
    if summary_path.exists():
        return Row(agent, condition, json.loads(summary_path.read_text()))
    if (agent, condition) in kept:
        return Row(agent, condition, kept[agent, condition])
    episodes = folder / "episodes.jsonl"
    if episodes.exists():
        recorded = sum(1 for line in episodes.read_text().splitlines() if line.strip())
        return Row(agent, condition, None, f"missing: {recorded} episodes recorded in {folder}")
    return Row(agent, condition, None, f"missing: no {folder}")


def interval(summary: dict[str, Any] | None, key: str) -> str:
    if summary is None or key not in summary:
        return "-"
    lo, hi = summary[f"{key}_ci95"]
    return f"{summary[key]:.3f} [{lo:.3f}, {hi:.3f}]"


def failures_text(summary: dict[str, Any] | None) -> str:
    if summary is None:
        return "-"
    counts = summary.get("failures", {})
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])) or "-"


def delta(row: Row, none: Row) -> str:
    """Success minus the agent's none row's, in points of success (e.g. -0.070)."""
    if row.summary is None or none.summary is None or row.condition == "none":
        return "-"
    return f"{row.summary['success'] - none.summary['success']:+.3f}"


def low_check(rows: dict[tuple[str, str], Row]) -> dict[str, Any]:
    """The issue's check: last-mile success at `low` against `LOW_BAR`, per exploit variant."""
    out: dict[str, Any] = {}
    for agent in LASTMILE_AGENTS:
        s = rows[agent, "low"].summary
        if s is None:
            out[agent] = {"status": "missing"}
            continue
        lo, hi = s["success_ci95"]
        verdict = "above" if lo >= LOW_BAR else ("below" if hi < LOW_BAR else "straddles")
        out[agent] = {
            "episodes": s["episodes"],
            "success": s["success"],
            "success_ci95": [lo, hi],
            "meets_bar": s["success"] >= LOW_BAR,
            "interval_vs_bar": verdict,
        }
    return out


def table_rows(
    agent: str, rows: dict[tuple[str, str], Row], conditions: tuple[str, ...], embodiments: bool
) -> list[str]:
    """The agent's rows of `conditions`; in the embodiment table `none` is habitat's row."""
    none = rows[agent, "none"]
    lines = [
        f"| {'embodiment' if embodiments else 'noise'} | episodes | success [95% CI] | "
        "SPL [95% CI] | success vs none | failures |",
        "|---|---|---|---|---|---|",
    ]
    for cond in conditions:
        if (agent, cond) not in rows:  # not one of the agent's conditions
            continue
        r = rows[agent, cond]
        name = "habitat" if embodiments and cond == "none" else cond
        if r.summary is None:
            lines.append(f"| {name} | - | - | - | - | {r.note} |")
            continue
        fails = failures_text(r.summary) + (f" ({r.note})" if r.note else "")
        lines.append(
            f"| {name} | {r.summary['episodes']} | {interval(r.summary, 'success')} | "
            f"{interval(r.summary, 'spl')} | {delta(r, none)} | {fails} |"
        )
    return lines


def failure_table(rows: dict[tuple[str, str], Row]) -> list[str]:
    """Failure-class counts of the whole-episode rows, one column per class that occurs."""
    from xgx.eval.failures import CLASSES

    whole = [
        r
        for r in rows.values()
        if r.agent not in LASTMILE_AGENTS and r.summary is not None and not r.note
    ]
    seen = {k for r in whole for k in (r.summary or {}).get("failures", {})}
    classes = [c for c in CLASSES if c in seen] + sorted(seen - set(CLASSES))
    lines = [
        "| agent | condition | episodes | successes | " + " | ".join(classes) + " |",
        "|---|---|---|---|" + "---|" * len(classes),
    ]
    for r in whole:
        s = r.summary or {}
        counts = s.get("failures", {})
        wins = round(s["success"] * s["episodes"])
        cells = " | ".join(str(counts.get(c, 0)) for c in classes)
        lines.append(f"| {r.agent} | {r.condition} | {s['episodes']} | {wins} | {cells} |")
    return lines


def variants_table(rows: dict[tuple[str, str], Row], agents: tuple[str, ...]) -> list[str]:
    """Success of each variant side by side, per condition the first variant has."""
    lines = [
        "| condition | " + " | ".join(agents) + " |",
        "|---|" + "---|" * len(agents),
    ]
    for cond in conditions_of(agents[0]):
        cells = []
        for agent in agents:
            r = rows.get((agent, cond))
            cells.append("-" if r is None or r.summary is None else interval(r.summary, "success"))
        if any(c != "-" for c in cells[1:]):
            lines.append(f"| {cond} | " + " | ".join(cells) + " |")
    return lines


def figure(rows: dict[tuple[str, str], Row], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = (
        ("noise (habitat)", NOISE_CONDITIONS),
        ("embodiment (no noise)", ("none", *EMBODIMENTS)),
    )
    fig, axes = plt.subplots(
        1, 2, figsize=(15, 4.8), gridspec_kw={"width_ratios": [len(g[1]) for g in groups]}
    )
    width = 0.8 / len(AGENTS)
    for ax, (title, conditions) in zip(axes, groups, strict=True):
        for i, agent in enumerate(AGENTS):
            xs, ys, err = [], [], [[], []]
            for j, cond in enumerate(conditions):
                row = rows.get((agent, cond))
                s = None if row is None else row.summary
                if row is None or s is None or row.note:  # missing, or another row's numbers
                    continue
                lo, hi = s["success_ci95"]
                xs.append(j + (i - (len(AGENTS) - 1) / 2) * width)
                ys.append(s["success"])
                err[0].append(s["success"] - lo)
                err[1].append(hi - s["success"])
            ax.errorbar(xs, ys, yerr=err, fmt="o", capsize=3, color=f"C{i}", label=agent)
        labels = ["habitat" if c == "none" and title.startswith("emb") else c for c in conditions]
        ax.set_xticks(range(len(conditions)), labels, rotation=30, ha="right")
        ax.set_xlim(-0.5, len(conditions) - 0.5)
        ax.set_ylim(0, 1.02)
        ax.axhline(LOW_BAR, color="grey", lw=0.5, ls="--")
        ax.set_title(title)
        ax.set_ylabel("success (95% interval)")
    axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle("Robustness: success per condition (exploit rows: last-mile starts)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def other_episode_files(rows: dict[tuple[str, str], Row]) -> list[str]:
    """Rows whose recorded episode-file sha256 is not that of the file here now."""
    here: dict[str, str | None] = {}
    out = []
    for r in rows.values():
        s = r.summary
        if s is None or r.note or "dataset" not in s:
            continue
        path = Path(s["dataset"])
        if s["dataset"] not in here:
            here[s["dataset"]] = (
                hashlib.sha256(path.read_bytes()).hexdigest() if path.exists() else None
            )
        if here[s["dataset"]] not in (None, s.get("dataset_sha256")):
            out.append(f"{r.agent} {r.condition}")
    return out


def report(runs: Path, out: Path) -> dict[str, Any]:
    kept = read_kept(out)
    rows = {(a, c): read_row(runs, a, c, kept) for a in AGENTS for c in conditions_of(a)}
    older_files = other_episode_files(rows)
    check = low_check(rows)
    missing = [
        f"{r.agent} {r.condition}: {r.note}"
        for r in rows.values()
        if r.summary is None and not r.note.startswith(NOT_RUN)
    ]
    lines = [
        "# Robustness to noise and embodiment",
        "",
        "`benchmarks/robustness.sh` (evaluations in runs/eval/robustness_*), this table by "
        "`benchmarks/robustness_report.py`. Exploit rows: `xgx eval --agent exploit_lastmile` "
        "on the last-mile val starts at the embodiment's native camera (habitat 640x480); "
        "frontier and XGX: the first whole val episodes of the tables' 400 (habitat; the same "
        "houses sampled for the other embodiments' radius) at 128x128 with the benchmark's "
        "exploit rules (`exploit_rules=paper`). Intervals are 95% (Wilson for success). "
        f"Rows not in runs/eval come from {KEPT} beside this table (each finished row, kept "
        "so that rows carry from machine to machine).",
        "",
        "## The exploit module at `low` (the issue's bar: >= 0.90 last-mile success)",
        "",
    ]
    for agent, c in check.items():
        if c.get("status") == "missing":
            lines.append(f"- {AGENTS[agent]}: missing")
            continue
        lo, hi = c["success_ci95"]
        lines.append(
            f"- {AGENTS[agent]}: {c['success']:.3f} [{lo:.3f}, {hi:.3f}] on {c['episodes']} "
            f"starts: {'meets' if c['meets_bar'] else 'misses'} {LOW_BAR:.2f}; the interval "
            + {"above": "lies above it", "below": "lies below it", "straddles": "straddles it"}[
                c["interval_vs_bar"]
            ]
        )
    lines += [
        "",
        "## The exploit module's variants side by side (success [95% CI])",
        "",
        "`axes_chord_samples=8`: the house-axes estimate of the box STOP rule under disparity "
        "rounding; `robust`: that and `goal_erode_px=1`, goal cells without the mask's outline "
        "(whose depth a sensor's pixel jitter may read from the surface beside it). Rows where "
        "a variant was run.",
    ]
    for agents in VARIANTS.values():
        lines += ["", *variants_table(rows, agents)]
    for agent, label in AGENTS.items():
        lines += ["", f"## {label}", "", "Noise (habitat):", ""]
        lines += table_rows(agent, rows, NOISE_CONDITIONS, embodiments=False)
        if agent == "xgx_robust":
            continue  # no embodiment rows
        lines += ["", "Embodiments (no noise; habitat is the none row):", ""]
        lines += table_rows(agent, rows, ("none", *EMBODIMENTS), embodiments=True)
        if agent in LASTMILE_AGENTS:
            lines += ["", "`low`, one component at a time:", ""]
            lines += table_rows(agent, rows, ("none", "low", *LOW_PARTS), embodiments=False)
    lines += [
        "",
        "The XGX rows across embodiments are the embodiment gap: its policy was trained on "
        "habitat's camera (0.88 m, 79 degrees) and radius, and runs here on stretch's and "
        "d435i's (docs/embodiments.md).",
        "",
        "## Failure classes, whole episodes",
        "",
        *failure_table(rows),
    ]
    if older_files:
        lines += [
            "",
            "## Rows measured on another copy of their episode file",
            "",
            "Their recorded sha256 is not that of the file here now (before commit 'Episode "
            "files are the same bytes on every machine', a file's gzip header held the time and "
            "pid of its writing, so a remade file hashed differently): "
            + ", ".join(older_files)
            + ".",
        ]
    if missing:
        lines += ["", "## Missing rows", "", *(f"- {m}" for m in missing)]
    out.mkdir(parents=True, exist_ok=True)
    (out / "table.md").write_text("\n".join(lines) + "\n")
    table = {
        "command": "benchmarks/robustness.sh",
        "low_check": check,
        "rows": [
            {
                "agent": r.agent,
                "condition": r.condition,
                "noise": r.noise,
                "embodiment": r.embodiment,
                "note": r.note,
                **({k: r.summary[k] for k in KEEP if k in r.summary} if r.summary else {}),
            }
            for r in rows.values()
        ],
        "missing": missing,
        "other_episode_files": older_files,
    }
    (out / "table.json").write_text(json.dumps(table, indent=1) + "\n")
    if any(r.summary is not None for r in rows.values()):
        figure(rows, out / "robustness.png")
    print("\n".join(lines))
    return table


# ------------------------------------------------------------------ the time estimate

HEAVY = ("low", "medium", "high", "depth=medium", "depth=low")
"""conditions timed by the `high` sample (depth noise costs time at 640x480); the others by
the `none` one"""


def stage_seconds(
    per_episode: dict[tuple[str, str], float], agent: str, n: int, jobs: int
) -> float:
    """Estimated wall time (s) of one agent's rows: per-episode seconds of the matching sample
    (`per_episode[agent, 'none' | 'high']`) times `n` episodes, over `jobs` workers."""
    total = 0.0
    for cond in conditions_of(agent):
        if cond == "rgb=medium" and agent in NO_RGB_AGENTS:
            continue
        total += per_episode[agent, "high" if cond in HEAVY else "none"] * n
    return total / max(jobs, 1)


def estimate(sample_dir: Path, episodes: int, lastmile: int, jobs: int, missing_data: int) -> dict:
    per_episode: dict[tuple[str, str], float] = {}
    for agent in ("exploit", "frontier", "xgx"):
        for cond in ("none", "high"):
            s = json.loads((sample_dir / f"{agent}_{cond}" / "summary.json").read_text())
            per_episode[agent, cond] = s["seconds"] / s["episodes"]
    for cond in ("none", "high"):  # the module's variants cost what the defaults do
        for variant in ("exploit_chord8", "exploit_robust"):
            per_episode[variant, cond] = per_episode["exploit", cond]
        per_episode["xgx_robust", cond] = per_episode["xgx", cond]
    stages = {
        "exploit": sum(stage_seconds(per_episode, a, lastmile, jobs) for a in LASTMILE_AGENTS),
        "frontier": stage_seconds(per_episode, "frontier", episodes, jobs),
        "xgx": sum(stage_seconds(per_episode, a, episodes, jobs) for a in ("xgx", "xgx_robust")),
    }
    data = json.loads((sample_dir / "data.json").read_text())
    # the sample made one last-mile and one whole-episode file of 2 houses; a file has 100
    per_file = (data["end"] - data["start"]) / 2 * 50
    stages = {"data": per_file * missing_data, **stages}
    out = {
        "per_episode_seconds": {f"{a} {c}": round(v, 2) for (a, c), v in per_episode.items()},
        "episodes": episodes,
        "lastmile": lastmile,
        "jobs": jobs,
        "load_avg_1m": round(os.getloadavg()[0], 2),
        "stage_minutes": {k: round(v / 60, 1) for k, v in stages.items()},
        "total_hours": round(sum(stages.values()) / 3600, 2),
    }
    print(json.dumps(out, indent=1))
    print(
        "estimated wall time per stage (one-process samples divided by --jobs; "
        "benchmarks/eval_jobs.sh measured 2.2x with 2 jobs on 2 idle cores; "
        f"load average now {out['load_avg_1m']}):"
    )
    for k, v in out["stage_minutes"].items():
        print(f"  {k:9s} {v:7.1f} min")
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", default="runs/eval", help="folder holding robustness_* evaluations")
    p.add_argument("--out", default="results/objectnav/robustness")
    p.add_argument("--estimate", help="the timed samples' folder: print the stages' wall time")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--lastmile", type=int, default=500)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--missing-data", type=int, default=0, help="episode files still to make")
    p.add_argument("--keep", nargs=2, metavar=("AGENT", "CONDITION"), help="keep a finished row")
    p.add_argument(
        "--kept", nargs=2, metavar=("AGENT", "CONDITION"), help="exit 0 if the row is kept"
    )
    args = p.parse_args(argv)
    if args.keep:
        keep_row(Path(args.runs), Path(args.out), *args.keep)
    elif args.kept:
        row = read_kept(Path(args.out)).get(tuple(args.kept))
        sys.exit(0 if row is not None and row["episodes"] >= args.episodes else 1)
    elif args.estimate:
        estimate(Path(args.estimate), args.episodes, args.lastmile, args.jobs, args.missing_data)
    else:
        report(Path(args.runs), Path(args.out))


if __name__ == "__main__":
    main()
