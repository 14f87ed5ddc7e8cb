"""What the explorer learned (issue 21, item 4), from `xgx eval` folders of several agents on the
same episode file: per agent, overall and per goal category, success and SPL with 95% intervals,
coverage, how often and how soon the goal came into view, the explorer's P(STOP), and whether the
agent uses the houses' room priors; then the episodes the reference agent (the first name, e.g.
frontier) succeeds in and another fails, by the other's failure class and by category; and where
the SPL goes on the episodes every agent succeeds in (steps before and after the goal was first
seen, path over geodesic, collisions).

    python benchmarks/explorer_analysis.py DIR [DIR ...] --names A B ... \\
        [--out results/objectnav/explorer_analysis] [--max-steps 500]

Each DIR is one `xgx eval` out-dir (its episodes.jsonl, and summary.json when there is one: every
dataset sha256 must agree). Episodes are matched by `episode_id`; only those in every folder
count. The command behind results/ (it lives in a benchmarks/*.sh script, after the evaluations
it reads):

    python benchmarks/explorer_analysis.py runs/eval/explorer_frontier runs/eval/explorer_xgx \\
        --names frontier xgx --out results/objectnav/explorer_analysis

which writes results/objectnav/explorer_analysis/analysis.json (also printed),
results/objectnav/explorer_analysis/analysis.md and results/objectnav/explorer_analysis/analysis.png
(per-category success of each agent, and the room-prior ratio).

Per-episode quantities are the eval records' trace facts (`xgx.eval.trace`): success, spl,
coverage, `gt_goal_seen`, `gt_goal_first_seen_step`, `explore_stop_prob_mean`,
`goal_room_first_entered_step`, `goal_room_step_fraction_before_seen`,
`goal_room_area_fraction`. Records written before a fact existed lack it: the first-seen step and
P(STOP) are then recomputed from a kept trace (`xgx eval --trace`) with the same functions (its
probabilities are rounded to 4 decimals), and otherwise the column says n/a (the room facts need
the house and its grid: re-evaluate).

Statistics, with the intervals `xgx eval`'s summary uses (`xgx.task.metrics`): Wilson for
proportions (success, goal seen, goal room entered before the goal was seen), mean +- 1.96 s/sqrt(n)
otherwise (clipped to the quantity's range). The median steps to first seen is over the episodes
where the goal came into view (their number is beside it). P(STOP) is the mean over episodes of
each episode's mean over the explorer's own steps (null for agents without probabilities). The
room-prior ratio of an episode is its share of steps in goal rooms before the goal was first seen
over the goal rooms' share of the navigable area; its mean above 1 says the agent goes to the
goal's rooms more than an explorer that ignores priors would. (That baseline is generous: seeing
the goal ends the count, and entering its room tends to bring it into view, so an explorer
ignoring priors lands below 1; the reference agent's ratio is the fair comparison.)
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from xgx.eval import failures
from xgx.eval.trace import EpisodeTrace, explore_stop_prob_mean, first_seen_step
from xgx.task import metrics
from xgx.task.spec import CATEGORIES, MAX_STEPS
from xgx.utils.runs import read_jsonl

OUT = "results/objectnav/explorer_analysis"
MISSING: Any = object()
"""a fact the record does not have (an older evaluation), as opposed to a null one"""


# ------------------------------------------------------------------ per-episode quantities


def _trace(record: dict[str, Any]) -> EpisodeTrace | None:
    t = record.get("trace")
    return EpisodeTrace.from_json(t) if t else None


def fact(
    record: dict[str, Any], key: str, from_trace: Callable[[EpisodeTrace], Any] | None = None
) -> Any:
    """`record[key]` (may be None), else recomputed from its kept trace, else `MISSING`."""
    if key in record:
        return record[key]
    trace = _trace(record) if from_trace is not None else None
    if trace is not None and from_trace is not None:
        return from_trace(trace)
    return MISSING


def first_seen(record: dict[str, Any]) -> Any:
    return fact(record, "gt_goal_first_seen_step", first_seen_step)


def p_stop(record: dict[str, Any]) -> Any:
    return fact(record, "explore_stop_prob_mean", explore_stop_prob_mean)


def goal_seen(record: dict[str, Any]) -> Any:
    """Whether ground truth ever showed the goal (`gt_goal_seen`, else from the first-seen
    step; MISSING without either)."""
    if "gt_goal_seen" in record:
        return bool(record["gt_goal_seen"])
    seen = first_seen(record)
    return MISSING if seen is MISSING else seen is not None


def room_ratio(record: dict[str, Any]) -> float | None:
    """Share of the steps before first seen in goal rooms / their area share; None if either is
    missing or null (or the area share is 0)."""
    share = record.get("goal_room_step_fraction_before_seen")
    area = record.get("goal_room_area_fraction")
    if share is None or area is None or area <= 0:
        return None
    return float(share) / float(area)


def entered_before_seen(record: dict[str, Any]) -> Any:
    """Whether the agent stood in a goal room strictly before the goal first came into view
    (MISSING without the room facts)."""
    entered = record.get("goal_room_first_entered_step", MISSING)
    seen = first_seen(record)
    if entered is MISSING or seen is MISSING:
        return MISSING
    return entered is not None and (seen is None or entered < seen)


# ------------------------------------------------------------------ statistics


def proportion(flags: list[bool]) -> dict[str, Any] | None:
    """Share with its Wilson 95% interval; None for no values."""
    if not flags:
        return None
    mean, lo, hi = metrics.wilson_ci95(sum(bool(f) for f in flags), len(flags))
    return {"mean": mean, "ci95": [lo, hi], "n": len(flags)}


def mean(values: list[float], lo: float = -math.inf, hi: float = math.inf) -> dict[str, Any] | None:
    """Mean with its normal-approximation 95% interval clipped to [lo, hi]; None for no values."""
    if not values:
        return None
    m, a, b = metrics.mean_ci95(values)
    return {"mean": m, "ci95": [max(a, lo), min(b, hi)], "n": len(values)}


def present(values: list[Any]) -> list[Any]:
    return [v for v in values if v is not MISSING and v is not None]


def group_stats(records: list[dict[str, Any]]) -> dict[str, Any]:
    """The statistics of one agent on a set of episodes (see the module docstring)."""
    steps = [int(s) for s in present([first_seen(r) for r in records])]
    shares = present([r.get("goal_room_step_fraction_before_seen") for r in records])
    areas = present(
        [
            r.get("goal_room_area_fraction")
            for r in records
            if r.get("goal_room_step_fraction_before_seen") is not None
        ]
    )
    return {
        "episodes": len(records),
        "success": proportion([bool(r["success"]) for r in records]),
        "spl": mean([float(r["spl"]) for r in records if "spl" in r], 0.0, 1.0),
        "coverage": mean([float(r["coverage"]) for r in records if "coverage" in r], 0.0, 1.0),
        "goal_seen": proportion([s for s in map(goal_seen, records) if s is not MISSING]),
        "first_seen_step_median": statistics.median(steps) if steps else None,
        "first_seen_episodes": len(steps),
        "explore_stop_prob": mean([float(p) for p in present([p_stop(r) for r in records])], 0, 1),
        "goal_room_share_before_seen": mean([float(s) for s in shares], 0.0, 1.0),
        "goal_room_area_share": mean([float(a) for a in areas], 0.0, 1.0),
        "room_prior_ratio": mean(present([room_ratio(r) for r in records]), 0.0),
        "goal_room_entered_before_seen": proportion(
            [bool(e) for e in (entered_before_seen(r) for r in records) if e is not MISSING]
        ),
    }


def categories_of(records: list[dict[str, Any]]) -> list[str]:
    """The goal categories present, in the task's order (others after, sorted)."""
    have = {r["object_category"] for r in records}
    return [c for c in CATEGORIES if c in have] + sorted(have - set(CATEGORIES))


def agent_stats(records: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "overall": group_stats(records),
        "by_category": {
            c: group_stats([r for r in records if r["object_category"] == c])
            for c in categories_of(records)
        },
    }


def reference_wins(
    ref: list[dict[str, Any]], other: list[dict[str, Any]], max_steps: int
) -> dict[str, Any]:
    """Episodes (paired) the reference succeeds in and `other` fails: how many, which, why
    (`other`'s failure class, `xgx.eval.failures`), by category, and what both did there."""
    wins = [(a, b) for a, b in zip(ref, other, strict=True) if a["success"] and not b["success"]]
    losses = [(a, b) for a, b in zip(ref, other, strict=True) if b["success"] and not a["success"]]
    classes = Counter(failures.classify(b, max_steps) for _, b in wins)
    by_category = {
        c: {
            "reference_wins": sum(a["object_category"] == c for a, _ in wins),
            "other_wins": sum(a["object_category"] == c for a, _ in losses),
        }
        for c in categories_of(ref)
    }
    ref_seen = present([first_seen(a) for a, _ in wins])
    other_seen = present([first_seen(b) for _, b in wins])
    return {
        "reference_wins": len(wins),
        "other_wins": len(losses),
        "episodes": [a["episode_id"] for a, _ in wins],
        "by_failure_class": dict(sorted(classes.items(), key=lambda kv: (-kv[1], kv[0]))),
        "by_category": by_category,
        "there": {
            "reference_coverage": mean([float(a["coverage"]) for a, _ in wins], 0.0, 1.0),
            "other_coverage": mean([float(b["coverage"]) for _, b in wins], 0.0, 1.0),
            "reference_first_seen_step_median": statistics.median(ref_seen) if ref_seen else None,
            "other_goal_seen": proportion(
                [s for s in (goal_seen(b) for _, b in wins) if s is not MISSING]
            ),
            "other_first_seen_step_median": (statistics.median(other_seen) if other_seen else None),
            "other_goal_room_entered": proportion(
                [
                    b["goal_room_first_entered_step"] is not None
                    for _, b in wins
                    if "goal_room_first_entered_step" in b
                ]
            ),
        },
    }


# ------------------------------------------------------------------ inputs


def episode_key(record: dict[str, Any]) -> str:
    return str(record.get("episode_id", record.get("episode_index")))


def load_folders(dirs: list[str], names: list[str]) -> tuple[dict[str, list[dict]], dict]:
    """Each folder's records on the episodes every folder holds (in the first's order), and
    what was read: per agent the folder, its dataset, and how many episodes it had."""
    if len(dirs) != len(names):
        raise SystemExit(f"explorer_analysis: {len(dirs)} folders but {len(names)} names")
    if len(set(names)) != len(names):
        raise SystemExit(f"explorer_analysis: names must differ, got {names}")
    by_agent: dict[str, dict[str, dict[str, Any]]] = {}
    sources: dict[str, dict[str, Any]] = {}
    for d, name in zip(dirs, names, strict=True):
        path = Path(d) / "episodes.jsonl" if Path(d).is_dir() else Path(d)
        records = read_jsonl(path)
        if not records:
            raise SystemExit(f"explorer_analysis: no episode records in {path}")
        summary_path = path.parent / "summary.json"
        summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
        by_agent[name] = {episode_key(r): r for r in records}
        sources[name] = {
            "folder": d,
            "dataset": summary.get("dataset"),
            "dataset_sha256": summary.get("dataset_sha256"),
            "agent": summary.get("agent"),
            "episodes_read": len(records),
        }
    shas = {s["dataset_sha256"] for s in sources.values() if s["dataset_sha256"]}
    if len(shas) > 1:
        raise SystemExit(
            "explorer_analysis: the folders evaluated different episode files: "
            + ", ".join(f"{n} {s['dataset_sha256'][:12]}" for n, s in sources.items())
        )
    first = by_agent[names[0]]
    common = [k for k in first if all(k in by_agent[n] for n in names)]
    for k in common:
        cats = {by_agent[n][k]["object_category"] for n in names}
        if len(cats) > 1:
            raise SystemExit(f"explorer_analysis: episode {k} has goals {sorted(cats)}")
    for n in names:
        sources[n]["episodes_used"] = len(common)
    return {n: [by_agent[n][k] for k in common] for n in names}, sources


def common_successes(records: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Where the SPL goes, on the episodes every agent succeeds in (so each agent's path ends at
    the goal and the numbers compare like with like): per agent, SPL, steps, the steps before
    the goal was first seen and after it, path length over the geodesic distance, collisions
    (means with 95% intervals; None where the records lack the field)."""
    names = list(records)
    common = [
        k for k in range(len(records[names[0]])) if all(records[a][k]["success"] for a in names)
    ]
    agents = {}
    for a in names:
        rs = [records[a][k] for k in common]
        seen = [
            (float(r["num_steps"]), float(s))
            for r in rs
            if (s := first_seen(r)) not in (MISSING, None)
        ]
        ratios = [float(r["path_length"]) / float(r["geodesic_distance"]) for r in rs
                  if r.get("path_length") is not None and r.get("geodesic_distance")]  # fmt: skip
        agents[a] = {
            "spl": mean([float(r["spl"]) for r in rs], 0.0, 1.0),
            "steps": mean([float(r["num_steps"]) for r in rs], 0.0),
            "steps_before_seen": mean([s for _, s in seen], 0.0),
            "steps_after_seen": mean([n - s for n, s in seen], 0.0),
            "path_over_geodesic": mean(ratios, 1.0),
            "collisions": mean([float(r["collisions"]) for r in rs if "collisions" in r], 0.0),
        }
    return {"episodes": len(common), "agents": agents}


def analyse(records: dict[str, list[dict[str, Any]]], max_steps: int = MAX_STEPS) -> dict[str, Any]:
    """The whole analysis (see the module docstring): `agents` (name -> overall and per-category
    statistics) and `reference_wins` (other name -> `reference_wins`)."""
    names = list(records)
    ref = names[0]
    return {
        "reference": ref,
        "episodes": len(records[ref]),
        "categories": categories_of(records[ref]),
        "agents": {n: agent_stats(records[n]) for n in names},
        "common_successes": common_successes(records),
        "reference_wins": {
            n: reference_wins(records[ref], records[n], max_steps) for n in names[1:]
        },
    }


# ------------------------------------------------------------------ outputs


def fmt(stat: Any, digits: int = 3, ci: bool = True) -> str:
    """A statistic as text: 'n/a' when missing, mean [lo, hi] when it has an interval."""
    if stat is None:
        return "n/a"
    if isinstance(stat, dict):
        m = f"{stat['mean']:.{digits}f}"
        if not ci:
            return m
        lo, hi = stat["ci95"]
        return f"{m} [{lo:.{digits}f}, {hi:.{digits}f}]"
    if isinstance(stat, float):
        return f"{stat:.{digits}f}" if not stat.is_integer() else f"{stat:.0f}"
    return str(stat)


COLUMNS = (
    "| agent | episodes | success | SPL | coverage | goal seen | median steps to first seen (n) "
    "| explorer P(STOP) | steps in goal rooms before seen | goal rooms' area | room-prior ratio "
    "| entered a goal room before seen |",
    "|---|---|---|---|---|---|---|---|---|---|---|---|",
)


def row(label: str, s: dict[str, Any]) -> str:
    median = s["first_seen_step_median"]
    steps = "n/a" if median is None else f"{fmt(float(median), 1)} ({s['first_seen_episodes']})"
    cells = [
        label,
        str(s["episodes"]),
        fmt(s["success"]),
        fmt(s["spl"]),
        fmt(s["coverage"], ci=False),
        fmt(s["goal_seen"], ci=False),
        steps,
        fmt(s["explore_stop_prob"], 4, ci=False),
        fmt(s["goal_room_share_before_seen"], ci=False),
        fmt(s["goal_room_area_share"], ci=False),
        fmt(s["room_prior_ratio"], 2),
        fmt(s["goal_room_entered_before_seen"], ci=False),
    ]
    return "| " + " | ".join(cells) + " |"


def common_lines(c: dict[str, Any]) -> list[str]:
    """The section of `common_successes`."""
    return [
        f"## Where the SPL goes: the {c['episodes']} episodes every agent succeeds in",
        "",
        "| agent | SPL | steps | steps before the goal was first seen | steps after | "
        "path / geodesic | collisions |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {n} | {fmt(a['spl'])} | {fmt(a['steps'], 1)} | {fmt(a['steps_before_seen'], 1)} | "
            f"{fmt(a['steps_after_seen'], 1)} | {fmt(a['path_over_geodesic'], 2)} | "
            f"{fmt(a['collisions'], 1)} |"
            for n, a in c["agents"].items()
        ),
    ]


def markdown(result: dict[str, Any], sources: dict[str, Any]) -> str:
    ref = result["reference"]
    agents = result["agents"]
    lines = [
        "# What the explorer learned",
        "",
        f"{result['episodes']} episodes common to every folder; reference agent: {ref}. "
        "Intervals: 95% (Wilson for success, mean +- 1.96 s/sqrt(n) otherwise). "
        "Room-prior ratio: share of the steps before the goal was first seen spent in the goal's "
        "rooms, over those rooms' share of the navigable area (> 1: more than chance).",
        "",
        "Sources: "
        + "; ".join(
            f"{n}: {s['folder']} ({s['episodes_read']} records, dataset "
            f"{(s['dataset_sha256'] or 'unknown')[:12]})"
            for n, s in sources.items()
        ),
        "",
        "## Overall",
        "",
        *COLUMNS,
        *(row(n, a["overall"]) for n, a in agents.items()),
        "",
        *common_lines(result["common_successes"]),
        "",
        "## Per goal category",
        "",
        *COLUMNS,
    ]
    for c in result["categories"]:
        lines += [row(f"{c}: {n}", a["by_category"][c]) for n, a in agents.items()]
    for other, w in result["reference_wins"].items():
        t = w["there"]
        lines += [
            "",
            f"## Where {ref} succeeds and {other} fails",
            "",
            f"{w['reference_wins']} episodes ({other} succeeds where {ref} fails in "
            f"{w['other_wins']}). There, {other} saw the goal in "
            f"{fmt(t['other_goal_seen'], ci=False)} of them (median first seen at step "
            f"{fmt(t['other_first_seen_step_median'], 1)}, {ref} at step "
            f"{fmt(t['reference_first_seen_step_median'], 1)}), entered a goal room in "
            f"{fmt(t['other_goal_room_entered'], ci=False)}, covered "
            f"{fmt(t['other_coverage'], ci=False)} of the house against {ref}'s "
            f"{fmt(t['reference_coverage'], ci=False)}.",
            "",
            f"| {other}'s failure class | episodes |",
            "|---|---|",
            *(f"| {k} | {v} |" for k, v in w["by_failure_class"].items()),
            "",
            f"| category | {ref} wins | {other} wins |",
            "|---|---|---|",
            *(
                f"| {c} | {v['reference_wins']} | {v['other_wins']} |"
                for c, v in w["by_category"].items()
            ),
        ]
    return "\n".join(lines) + "\n"


def plot(result: dict[str, Any], path: Path) -> Path:
    """Per-category success of each agent (left) and the room-prior ratio (right), 95% bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    groups = [*result["categories"], "all"]
    names = list(result["agents"])
    width = 0.8 / len(names)
    x = np.arange(len(groups))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), dpi=120)
    for ax, key, label, title in (
        (axes[0], "success", "success", "success per goal category"),
        (
            axes[1],
            "room_prior_ratio",
            "room-prior ratio",
            "share of steps before first seen in goal rooms / their area share",
        ),
    ):
        for k, name in enumerate(names):
            a = result["agents"][name]
            stats = [a["by_category"][g] if g != "all" else a["overall"] for g in groups]
            pos = x + (k - (len(names) - 1) / 2) * width
            for p, s in zip(pos, stats, strict=True):
                if s[key] is None:
                    ax.text(p, 0.02, "n/a", ha="center", va="bottom", fontsize=6, rotation=90)
            have = [(p, s[key]) for p, s in zip(pos, stats, strict=True) if s[key] is not None]
            if not have:
                # a bar of height 0: nothing drawn, the agent keeps its colour in the legend
                ax.bar(pos[:1], [0.0], width, color=f"C{k}", label=f"{name} (n/a)")
                continue
            ps = [p for p, _ in have]
            ms = np.array([s["mean"] for _, s in have])
            err = np.array([[s["mean"] - s["ci95"][0], s["ci95"][1] - s["mean"]] for _, s in have])
            ax.bar(ps, ms, width, yerr=err.clip(0).T, capsize=2, color=f"C{k}", label=name)
        if key == "room_prior_ratio":
            ax.axhline(1.0, color="k", linestyle="--", linewidth=0.8)
        else:
            ax.set_ylim(0, 1.05)
        ax.set_xticks(x, groups, rotation=20)
        ax.set_ylabel(label)
        ax.set_title(title, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{result['episodes']} episodes, 95% intervals")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dirs", nargs="+", help="xgx eval out-dirs (or episodes.jsonl files)")
    parser.add_argument("--names", nargs="+", help="one per folder; the first is the reference")
    parser.add_argument("--out", default=OUT, help="folder for analysis.{json,md,png}")
    parser.add_argument("--max-steps", type=int, default=MAX_STEPS, help="the evals' step limit")
    args = parser.parse_args(argv)
    names = args.names or [Path(d).name for d in args.dirs]
    records, sources = load_folders(args.dirs, names)
    result = analyse(records, args.max_steps)
    result["sources"] = sources
    result["command"] = "python benchmarks/explorer_analysis.py " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, indent=1)
    (out / "analysis.json").write_text(text + "\n")
    (out / "analysis.md").write_text(markdown(result, sources))
    plot(result, out / "analysis.png")
    sys.stdout.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
