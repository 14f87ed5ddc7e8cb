"""The report of `xgx benchmark objectnav`: tables shaped like the paper's on the main rows, the
earlier rows' own table, the ordering of our rows against the paper's, failure classes, bar and
failure charts, replays of XGX episodes.

The main rows (`stages.MAIN`) fill Tables 1-3, the bars and the failure chart (XGX: row (c),
else the earlier XGX row); the earlier rows (`stages.EARLIER`) keep one table of their own and
their orderings. A row without a result to report (`stages.result_problem`: not evaluated yet,
training unfinished, ...) is listed with the reason. The replays stay those of the earlier XGX
rows, which the benchmark evaluated with traces (the study's evaluations have none).
"""

from __future__ import annotations

import json
import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from xgx.bench.benchmark.stages import (
    CAMERA,
    EARLIER,
    MAIN,
    VAL,
    BenchmarkConfig,
    Method,
    methods,
    result_problem,
    val_houses,
)
from xgx.eval import failures


def _ci(s: dict[str, Any], key: str, pct: bool = True) -> str:
    if key not in s:
        return "-"
    k = 100.0 if pct else 1.0
    lo, hi = s[f"{key}_ci95"]
    return f"{k * s[key]:.1f} [{k * lo:.1f}, {k * hi:.1f}]"


def load_results() -> tuple[dict[str, dict[str, Any]], dict[str, str]]:
    """The summaries of the rows that have one to report, by key, and why each other row has
    none (`stages.result_problem`)."""
    out, missing = {}, {}
    for m in methods():
        why = result_problem(m)
        if why is None:
            out[m.key] = json.loads(Path(m.result).read_text())
        else:
            missing[m.key] = why
    return out, missing


def count_table(counts: Mapping[str, dict[str, int]], episodes: Mapping[str, int]) -> list[str]:
    """A markdown table of failure classes (rows) by key (columns), then failures / episodes."""
    keys = list(counts)
    lines = ["| failure class | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
    for c in failures.CLASSES:
        if any(c in counts[k] for k in keys):
            lines.append(f"| {c} | " + " | ".join(str(counts[k].get(c, 0)) for k in keys) + " |")
    lines.append(
        "| **failures / episodes** | "
        + " | ".join(f"{sum(counts[k].values())} / {episodes[k]}" for k in keys)
        + " |"
    )
    return lines


def failure_table(records_by_key: dict[str, list[dict[str, Any]]]) -> list[str]:
    keys = [k for k in records_by_key if records_by_key[k]]
    counts = {k: failures.breakdown(records_by_key[k]) for k in keys}
    return count_table(counts, {k: len(records_by_key[k]) for k in keys})


def read_records(out_dir: str, n: int) -> list[dict[str, Any]]:
    path = Path(out_dir, "episodes.jsonl")
    if not path.exists():
        return []
    with path.open() as f:
        return [json.loads(line) for line, _ in zip(f, range(n), strict=False)]


def failure_counts(
    summary: dict[str, Any], records: list[dict[str, Any]]
) -> tuple[dict[str, int], int] | None:
    """A row's failure classes and episodes: from its episode records where the evaluation
    folder is here, else as its summary recorded them (`xgx eval`'s `failures`); None: neither."""
    if records:
        return failures.breakdown(records), len(records)
    if isinstance(summary.get("failures"), dict) and "episodes" in summary:
        return summary["failures"], summary["episodes"]
    return None


PAPER_ORDER: tuple[tuple[str, float, str, float, str], ...] = (
    ("rl_scratch", 27.9, "il", 57.6, "RL from scratch (DD-PPO) < IL (Habitat-Web)"),
    ("il", 57.6, "il_rl", 70.4, "IL < IL -> RL (PIRLNav, authors' implementation)"),
    ("frontier", 26.0, "xgx_seg", 72.9, "frontier exploration < XGX"),
    ("il_rl", 70.4, "xgx_seg", 72.9, "IL -> RL < XGX"),
    ("il_rl", 70.4, "il_rl_decomp_seg", 71.5, "IL -> RL < + decomposition"),
    ("il_rl_decomp_seg", 71.5, "xgx_seg", 72.9, "+ decomposition < + guidance (XGX)"),
    ("xgx_seg", 72.9, "xgx", 73.5, "XGX < XGX with ground-truth semantics"),
    (
        "il_rl_decomp",
        71.5,
        "xgx",
        72.9,
        "+ decomposition < + guidance, both with ground-truth semantics (the paper's: learned)",
    ),
)
"""The paper's success orderings (Tables 1 and 2, HM3D, %): (lower row, its success, higher
row, its success, what the pair is about), the rows named by our earlier rows' keys (`MAIN`
maps them to the main rows). The paper's XGX sees a learned segmenter."""

EARLIER_ROWS: dict[str, str] = {k: k for k in EARLIER}
"""`PAPER_ORDER`'s rows on the earlier rows"""


def ordering_lines(
    res: dict[str, dict[str, Any]],
    rows: Mapping[str, str] = MAIN,
    missing: Mapping[str, str] | None = None,
) -> list[str]:
    """One line per paper ordering on our `rows` (the paper's row -> our key): ours holds
    (intervals apart), holds within overlapping intervals, or is reversed; where a row has no
    result, which of the pair is `missing` (why: the report's list of missing rows)."""
    lines = []
    for lo, lo_paper, hi, hi_paper, what in PAPER_ORDER:
        a, b = res.get(rows[lo]), res.get(rows[hi])
        if a is None or b is None:
            gone = [f"`{rows[k]}`" for k in (lo, hi) if rows[k] in (missing or {})]
            note = f" (missing rows: {', '.join(gone)})" if gone else ""
            lines.append(f"- {what}: paper {lo_paper} < {hi_paper}; ours: not evaluated{note}")
            continue
        (a_lo, a_hi), (b_lo, b_hi) = a["success_ci95"], b["success_ci95"]
        overlap = a_hi >= b_lo and b_hi >= a_lo
        verdict = "holds" if a["success"] < b["success"] else "**reversed**"
        verdict += " (95% intervals overlap)" if overlap else ""
        lines.append(
            f"- {what}: paper {lo_paper} < {hi_paper}; ours {100 * a['success']:.1f} vs "
            f"{100 * b['success']:.1f}: {verdict}"
        )
    return lines


MAIN_TABLES: tuple[tuple[str, tuple[str, ...], tuple[str, ...], str], ...] = (
    (
        "Table 1: methods (paper Table 1)",
        ("rl_scratch", "il", "il_rl", "frontier", "xgx_seg", "xgx", "xgx_paper"),
        ("episodes", "success", "spl", "soft_spl"),
        "Success | SPL | soft SPL",
    ),
    (
        "Table 2: decomposition and guidance (paper Table 2)",
        ("il_rl", "il_decomp", "il_rl_decomp_seg", "xgx_seg", "il_rl_decomp", "xgx", "xgx_paper"),
        ("episodes", "success", "spl", "soft_spl"),
        "Success | SPL | soft SPL",
    ),
    (
        "Table 3: exploration (paper Table 3)",
        ("il_rl", "il_rl_decomp", "xgx", "xgx_paper", "frontier"),
        ("episodes", "success", "coverage", "scov"),
        "Success | %Cov | SCov",
    ),
)
"""(title, the paper's rows mapped by `MAIN`, columns, their names) of the main tables"""
EARLIER_TITLE = "Earlier runs: paper's exploit rules, STOP owned by the explorer, 384k frames"


def main_keys() -> list[str]:
    """The main rows' keys, each once, in `MAIN`'s order."""
    return list(dict.fromkeys(MAIN.values()))


def write_report(cfg: BenchmarkConfig) -> dict[str, Any]:
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res, missing = load_results()
    by_key = {m.key: m for m in methods()}

    def row(key: str, cols: tuple[str, ...]) -> str:
        m, s = by_key[key], res.get(key)
        if s is None:
            return (
                f"| {m.label} | {m.perception} | {m.frames} | "
                + " | ".join("-" for _ in cols)
                + " |"
            )
        vals = [str(s["episodes"])] + [_ci(s, c) for c in cols[1:]]
        return f"| {m.label} | {m.perception} | {m.frames} | " + " | ".join(vals) + " |"

    def table(title: str, keys: tuple[str, ...], cols: tuple[str, ...], names: str) -> list[str]:
        head = f"| method | goal perception | training | episodes | {names} |"
        return ["", f"## {title}", "", head, "|---" * (4 + len(cols) - 1) + "|"] + [
            row(k, cols) for k in keys
        ]

    lines = [
        "# ObjectNav benchmark (procedural MuJoCo houses)",
        "",
        "Command: `xgx benchmark objectnav` (resumable; `benchmarks/benchmark.sh`). All numbers",
        f"on the same validation episodes (`{VAL}`, {val_houses()} unseen houses), "
        f"{CAMERA}x{CAMERA} RGB-D;",
        "percentages with 95% intervals (Wilson for success, normal for the others).",
        "Tables 1-3: the agents of the STOP-ownership study (`results/objectnav/stop_owner/`)",
        "with the exploit module's default rules and each agent's default hand-over; the earlier",
        "rows (the paper's rules) keep their own table below.",
    ]
    for title, roles, cols, names in MAIN_TABLES:
        lines += table(title, tuple(MAIN[r] for r in roles), cols, names)
    earlier_cols = ("episodes", "success", "spl", "soft_spl", "coverage", "scov")
    lines += table(EARLIER_TITLE, EARLIER, earlier_cols, "Success | SPL | soft SPL | %Cov | SCov")
    lines += ["", "## Missing rows", ""]
    lines += [
        f"- `{k}` ({by_key[k].label}, {by_key[k].perception}): {why}" for k, why in missing.items()
    ] or ["Every row has its evaluation."]
    counts = {}
    for k, s in res.items():
        c = failure_counts(s, read_records(by_key[k].out_dir, cfg.episodes))
        if c is not None:
            counts[k] = c

    def classes(keys: list[str] | tuple[str, ...]) -> list[str]:
        have = [k for k in keys if k in counts]
        if not have:
            return ["No row here has its failure classes."]
        return count_table({k: counts[k][0] for k in have}, {k: counts[k][1] for k in have})

    lines += [
        "",
        "## Ordering against the paper (success)",
        "",
        "The paper's orderings (HM3D; its XGX and decomposition rows see a learned segmenter, so",
        "the learned rows are compared here) against ours on the main rows (XGX: row (c) of the",
        "STOP-ownership study). Why ours differ: `README.md` beside this file.",
        "",
        *ordering_lines(res, MAIN, missing),
        "",
        "The same on the earlier rows:",
        "",
        *ordering_lines(res, EARLIER_ROWS, missing),
        "",
        "## Failures (`xgx.eval.failures`, rules in docs/metrics.md)",
        "",
        "Main rows:",
        "",
        *classes(main_keys()),
        "",
        "Earlier rows:",
        "",
        *classes(EARLIER),
        "",
    ]
    (out / "benchmark.md").write_text("\n".join(lines) + "\n")
    report = {
        "validation": VAL,
        "rows": {"main": main_keys(), "earlier": list(EARLIER)},
        "missing": missing,
        "methods": {
            k: {
                "label": by_key[k].label,
                "perception": by_key[k].perception,
                "training": by_key[k].frames,
                "exploit_rules": by_key[k].exploit_rules,
                "failures": counts[k][0] if k in counts else None,
                **{
                    c: s.get(c)
                    for c in ("episodes", "success", "spl", "soft_spl", "coverage", "scov")
                },
                **{
                    f"{c}_ci95": s.get(f"{c}_ci95")
                    for c in ("success", "spl", "soft_spl", "coverage", "scov")
                },
                "command": s.get("command"),
            }
            for k, s in res.items()
        },
    }
    (out / "benchmark.json").write_text(json.dumps(report, indent=2) + "\n")
    _bar_chart(res, by_key, out / "bars.png")
    # XGX with ground-truth semantics (the learned segmenter's row is far lower): row (c), else
    # the earlier XGX row
    xgx = next((k for k in (MAIN["xgx"], "xgx") if k in counts), None)
    if xgx is not None:
        _failure_chart(*counts[xgx], xgx, out / "failures.png")
    return report


def _bar_chart(res: dict[str, dict[str, Any]], by_key: dict[str, Method], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    keys = [k for k in main_keys() if k in res]
    fig, ax = plt.subplots(figsize=(11, 4.5), dpi=110)
    x = np.arange(len(keys))
    for off, metric, colour in ((-0.2, "success", "#3b6fb6"), (0.2, "spl", "#e08a2c")):
        vals = np.array([res[k][metric] for k in keys])
        lo = np.array([res[k][f"{metric}_ci95"][0] for k in keys])
        hi = np.array([res[k][f"{metric}_ci95"][1] for k in keys])
        ax.bar(
            x + off, vals, 0.4, yerr=[vals - lo, hi - vals], capsize=3, label=metric, color=colour
        )
    labels = [
        textwrap.fill(by_key[k].label, 16)
        + ("\n[learned seg.]" if by_key[k].perception == "learned" else "")
        for k in keys
    ]
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(0, 1)
    ax.set_ylabel("fraction of episodes / SPL")
    ax.legend()
    ax.set_title("ObjectNav on procedural houses: success and SPL with 95% intervals", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _failure_chart(counts: dict[str, int], episodes: int, key: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    total = sum(counts.values())
    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=110)
    names = list(counts)[::-1]
    ax.barh(names, [100 * counts[n] / max(total, 1) for n in names], color="#b6473b")
    for i, n in enumerate(names):
        ax.text(100 * counts[n] / max(total, 1) + 0.5, i, str(counts[n]), va="center", fontsize=8)
    ax.set_xlabel(f"% of XGX's {total} failures ({episodes} episodes, row {key})")
    ax.set_title("Why XGX fails (automatic classes, docs/metrics.md)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def pick_replays(records: list[dict[str, Any]], n: int) -> list[int]:
    """Line numbers of the first success and the first failure of each class, most frequent
    class first, n in all."""
    picked: list[int] = []
    first_success = next((i for i, r in enumerate(records) if r.get("success")), None)
    if first_success is not None:
        picked.append(first_success)
    for c in failures.breakdown(records):
        i = next(i for i, r in enumerate(records) if failures.classify(r) == c)
        picked.append(i)
    return picked[:n]


def write_replays(cfg: BenchmarkConfig) -> list[str]:
    from xgx.eval.viewer import replay as viewer

    by_key = {m.key: m for m in methods()}
    for key in ("xgx", "xgx_seg"):
        records = read_records(by_key[key].out_dir, cfg.episodes)
        if records and "trace" in records[0]:
            break
    else:
        return []
    out = Path(cfg.out_dir, "replays")
    written = []
    for k, line in enumerate(pick_replays(records, cfg.replays)):
        r = records[line]
        label = "success" if r.get("success") else failures.classify(r)
        stem = out / f"{key}_{line}_{label}"
        argv = ["--records", str(Path(by_key[key].out_dir, "episodes.jsonl")), "--episode"]
        argv += [str(line), "--out", str(stem)] + (["--video"] if k == 1 else [])
        viewer.main(argv)
        written.append(str(stem))
    return written
