"""The report of `xgx benchmark objectnav`: tables shaped like the paper's, the ordering of our
rows against the paper's, failure classes, bar and failure charts, replays of XGX episodes."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path
from typing import Any

from xgx.bench.benchmark.stages import CAMERA, VAL, BenchmarkConfig, Method, methods, val_houses
from xgx.eval import failures


def _ci(s: dict[str, Any], key: str, pct: bool = True) -> str:
    if key not in s:
        return "-"
    k = 100.0 if pct else 1.0
    lo, hi = s[f"{key}_ci95"]
    return f"{k * s[key]:.1f} [{k * lo:.1f}, {k * hi:.1f}]"


def load_results() -> dict[str, dict[str, Any]]:
    out = {}
    for m in methods():
        p = Path(m.result)
        if p.exists():
            out[m.key] = json.loads(p.read_text())
    return out


def failure_table(records_by_key: dict[str, list[dict[str, Any]]]) -> list[str]:
    keys = [k for k in records_by_key if records_by_key[k]]
    lines = ["| failure class | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
    counts = {k: failures.breakdown(records_by_key[k]) for k in keys}
    for c in failures.CLASSES:
        if any(c in counts[k] for k in keys):
            lines.append(f"| {c} | " + " | ".join(str(counts[k].get(c, 0)) for k in keys) + " |")
    lines.append(
        "| **failures / episodes** | "
        + " | ".join(f"{sum(counts[k].values())} / {len(records_by_key[k])}" for k in keys)
        + " |"
    )
    return lines


def read_records(out_dir: str, n: int) -> list[dict[str, Any]]:
    path = Path(out_dir, "episodes.jsonl")
    if not path.exists():
        return []
    with path.open() as f:
        return [json.loads(line) for line, _ in zip(f, range(n), strict=False)]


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
"""The paper's success orderings (Tables 1 and 2, HM3D, %): (lower key, its success, higher
key, its success, what the pair is about). The paper's XGX sees a learned segmenter."""


def ordering_lines(res: dict[str, dict[str, Any]]) -> list[str]:
    """One line per paper ordering: ours holds (intervals apart), holds within overlapping
    intervals, or is reversed."""
    lines = []
    for lo, lo_paper, hi, hi_paper, what in PAPER_ORDER:
        a, b = res.get(lo), res.get(hi)
        if a is None or b is None:
            lines.append(f"- {what}: paper {lo_paper} < {hi_paper}; ours: not evaluated")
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


def write_report(cfg: BenchmarkConfig) -> dict[str, Any]:
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res = load_results()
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

    main_cols = ("episodes", "success", "spl", "soft_spl")
    lines = [
        "# ObjectNav benchmark (procedural MuJoCo houses)",
        "",
        "Command: `xgx benchmark objectnav` (resumable; `benchmarks/benchmark.sh`). All numbers",
        f"on the same validation episodes (`{VAL}`, {val_houses()} unseen houses), "
        f"{CAMERA}x{CAMERA} RGB-D;",
        "percentages with 95% intervals (Wilson for success, normal for the others).",
    ]
    lines += table(
        "Table 1: methods (paper Table 1)",
        ("rl_scratch", "il", "il_rl", "frontier", "xgx_seg", "xgx"),
        main_cols,
        "Success | SPL | soft SPL",
    )
    lines += table(
        "Table 2: decomposition and guidance (paper Table 2)",
        ("il_rl", "il_decomp", "il_rl_decomp_seg", "xgx_seg", "il_rl_decomp", "xgx"),
        main_cols,
        "Success | SPL | soft SPL",
    )
    lines += table(
        "Table 3: exploration (paper Table 3)",
        ("il_rl", "il_rl_decomp", "xgx", "frontier"),
        ("episodes", "success", "coverage", "scov"),
        "Success | %Cov | SCov",
    )
    records = {k: read_records(by_key[k].out_dir, cfg.episodes) for k in res}
    lines += [
        "",
        "## Ordering against the paper (success)",
        "",
        "The paper's orderings (HM3D; its XGX and decomposition rows see a learned segmenter, so",
        "the learned rows are compared here) against ours on the rows above. Why ours differ:",
        "`README.md` beside this file.",
        "",
        *ordering_lines(res),
        "",
        "## Failures (`xgx.eval.failures`, rules in docs/metrics.md)",
        "",
        *failure_table(records),
        "",
    ]
    (out / "benchmark.md").write_text("\n".join(lines) + "\n")
    report = {
        "validation": VAL,
        "methods": {
            k: {
                "label": by_key[k].label,
                "perception": by_key[k].perception,
                "training": by_key[k].frames,
                "failures": failures.breakdown(records[k]) if records.get(k) else None,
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
    # our main XGX row sees ground-truth semantics (the learned segmenter's row is far lower)
    xgx_records = records.get("xgx") or records.get("xgx_seg") or []
    if xgx_records:
        _failure_chart(xgx_records, out / "failures.png")
    return report


def _bar_chart(res: dict[str, dict[str, Any]], by_key: dict[str, Method], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    keys = [m.key for m in methods() if m.key in res]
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


def _failure_chart(records: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = failures.breakdown(records)
    total = sum(counts.values())
    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=110)
    names = list(counts)[::-1]
    ax.barh(names, [100 * counts[n] / max(total, 1) for n in names], color="#b6473b")
    for i, n in enumerate(names):
        ax.text(100 * counts[n] / max(total, 1) + 0.5, i, str(counts[n]), va="center", fontsize=8)
    ax.set_xlabel(f"% of XGX's {total} failures ({len(records)} episodes)")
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
