"""Tables and curves of the STOP-ownership study (issue 21), from benchmarks/stop_owner.sh.

Usage: python benchmarks/stop_owner_report.py [results/objectnav/stop_owner]
Reads il_*.json (xgx il summaries), eval_*.json (xgx eval summaries on the 400 val episodes),
curve_screen_*.csv and curve_screen2_*.csv (xgx train curves of the two screening rounds) and
scale/NAME/ (the scaled runs: train.json, curve.csv, sessions.jsonl); writes table.md, table.json
and curves.png there. Rows whose files do not exist yet are left out and listed as missing.
Table 2 comes twice: with the exploit module's rules the runs trained with ('range', the defaults
until the clear-line study; their files say 'default' when made before it), and with the
clear-line STOP rule, the defaults since (eval_NAME_clear_line.json, `benchmarks/stop_owner.sh
clear-line`).
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

IL_ROWS = [
    ("il_explorer", "BC, stop_owner=explorer (the paper; the RL runs' start)"),
    ("il_explorer_as_exploit", "the same, converted to stop_owner=exploit at inference"),
    ("il_exploit_keep", "BC, stop_owner=exploit, exploit-module steps kept"),
    ("il_exploit_drop", "BC, stop_owner=exploit, exploit-module steps dropped"),
]
SCREEN = [
    "xgx_explorer_executed",
    "xgx_explorer_behaviour",
    "xgx_noteacherstop_executed",
    "xgx_noteacherstop_behaviour",
    "xgx_exploit_executed",
    "xgx_exploit_behaviour",
    "ppo_explorer",
]
SCREEN2 = [
    "xgx_exploit_behaviour",
    "xgx_exploit_executed",
    "xgx_explorer_executed",
    "ppo_explorer",
    "xgx_exploit_behaviour_hofrontier",
]
HANDOVER_ROWS = [  # (eval name, label, what the frames column says)
    ("frontier", "frontier, its own hand-over (goal range <= 5 m)", "-"),
    ("frontier_handover_xgx", "frontier with XGX's hand-over (goal z-depth <= 2.5 m)", "-"),
    ("il_explorer_as_exploit_handover_frontier", "the RL start, converted, frontier's", "IL"),
    ("screen2_xgx_exploit_behaviour_handover_frontier", "round-2 XGX, frontier's", "384000"),
]
SCALE = [
    "xgx_exploit_behaviour_s0",
    "xgx_exploit_behaviour_s1",
    "xgx_explorer_executed_s0",
    "ppo_explorer_s0",
    "ppo_explorer_s1",
    "xgx_exploit_behaviour_splreward_s0",  # an extra row: the shaped SPL reward (--reward spl)
]
TABLE2 = [  # (row, label, [(seed, eval name, scaled run)])
    ("a", "(a) IL -> RL with PPO (explorer STOP, no exploit module)",
     [(0, "scale_ppo_explorer_s0_noexploit", "ppo_explorer_s0"),
      (1, "scale_ppo_explorer_s1_noexploit", "ppo_explorer_s1")]),
    ("b", "(b) (a) + the exploit module at inference",
     [(0, "scale_ppo_explorer_s0", "ppo_explorer_s0"), (1, "scale_ppo_explorer_s1", "ppo_explorer_s1")]),
    ("c", "(c) XGX: STOP owned by the exploit module, behaviour ratio",
     [(0, "scale_xgx_exploit_behaviour_s0", "xgx_exploit_behaviour_s0"),
      (1, "scale_xgx_exploit_behaviour_s1", "xgx_exploit_behaviour_s1")]),
    ("c'", "(c') XGX as the paper has it (explorer STOP, executed ratio)",
     [(0, "scale_xgx_explorer_executed_s0", "xgx_explorer_executed_s0")]),
    ("c spl", "extra, a shaped reward: (c) paid its episodes' SPL instead of success",
     [(0, "scale_xgx_exploit_behaviour_splreward_s0", "xgx_exploit_behaviour_splreward_s0")]),
]  # fmt: skip
TABLE2_REFS = [  # (eval name, label): the start and the baseline, on both splits
    ("il_explorer_as_exploit_handover_frontier", "the RL start (IL, converted, frontier's hand-over)"),
    ("frontier", "frontier, its own hand-over (goal range <= 5 m)"),
    ("frontier_handover_xgx", "frontier with XGX's hand-over (goal z-depth <= 2.5 m)"),
]  # fmt: skip
KEYS = ("success", "spl", "coverage", "scov")
CURVE_KEYS = (
    ("episode_success", "training success"),
    ("episode_spl", "training SPL"),
    ("explained_variance", "explained variance"),
    ("entropy", "entropy"),
    ("teacher_approx_kl", "teacher-step KL"),
    ("explore_approx_kl", "explore-step KL"),
    ("teacher_fraction", "teacher-step fraction"),
    ("anchor_kl", "KL to the start policy"),
)
WINDOW = 10
"""updates in the curves' running mean: each update ends only a few episodes"""


def fmt(summary: dict, key: str) -> str:
    if key not in summary:
        return "-"
    lo, hi = summary[f"{key}_ci95"]
    return f"{summary[key]:.3f} [{lo:.3f}, {hi:.3f}]"


def read_json(path: Path) -> dict | None:
    if not path.exists() or path.stat().st_size == 0:
        return None
    return json.loads(path.read_text())


def running_mean(values: list[float], window: int) -> list[float]:
    out = []
    for i in range(len(values)):
        finite = [v for v in values[max(0, i - window + 1) : i + 1] if math.isfinite(v)]
        out.append(sum(finite) / len(finite) if finite else float("nan"))
    return out


def pieces_text(sessions: Path) -> str:
    """`N piece(s), H h` of a run trained in pieces (its sessions.jsonl)."""
    pieces = (
        [json.loads(x) for x in sessions.read_text().splitlines() if x] if sessions.exists() else []
    )
    hours = sum(p["piece_seconds"] for p in pieces) / 3600
    return f"{len(pieces)} piece(s), {hours:.1f} h"


def run_cost(out: Path, run: str) -> str:
    """`frames (pieces, hours)` of a scaled run, from its train.json and sessions.jsonl."""
    train = read_json(out / "scale" / run / "train.json") or {}
    done = "" if train.get("finished") else ", unfinished"
    cost = pieces_text(out / "scale" / run / "sessions.jsonl")
    return f"{train.get('frames', '?')} ({cost}{done})"


RULES_TITLE = {
    "range": "the exploit module's rules the runs trained with ('range', the defaults then)",
    "clear_line": "the clear-line STOP rule, the exploit module's defaults since "
    "(exploit_rules=clear_line, benchmarks/clear_line.sh)",
}


def eval_name(name: str, rules: str) -> str:
    """The evaluation of `name` under the exploit module's `rules` (benchmarks/stop_owner.sh
    eval-scale NAME SPLIT RULES): row (a) has no exploit module, so no rules."""
    if rules == "range" or name.endswith("_noexploit"):
        return name
    return f"{name}_{rules}"


def above(a: dict, b: dict, key: str) -> bool:
    """a's 95% interval lies wholly above b's."""
    return a[f"{key}_ci95"][0] > b[f"{key}_ci95"][1]


def table2(out: Path, rules: str = "range") -> tuple[list[str], dict, list[str]]:
    """The Table-2 comparison on val and test under the exploit module's `rules`, and the
    issue's checks on it."""
    evals: dict[str, dict] = {split: {} for split in ("val", "test")}
    lines = [f"## Table 2: the scaled runs (1.536M frames each, the same IL start), {RULES_TITLE[rules]}", "",
             "| row | seed | frames (pieces, wall hours on 2 cores) | val success | val SPL | test success | test SPL |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    data: dict = {}
    for row, label, seeds in TABLE2:
        for seed, run_eval, run in seeds:
            name = eval_name(run_eval, rules)
            val = read_json(out / f"eval_{name}.json")
            test = read_json(out / "test" / f"eval_{name}.json")
            evals["val"][(row, seed)], evals["test"][(row, seed)] = val, test
            cells = [fmt(s, k) if s else "-" for s in (val, test) for k in ("success", "spl")]
            lines.append(f"| {label} | {seed} | {run_cost(out, run)} | " + " | ".join(cells) + " |")
            data[f"{row} s{seed}"] = {
                split: {k: s.get(k) for k in ("success", "success_ci95", "spl", "spl_ci95")}
                for split, s in (("val", val), ("test", test))
                if s
            }
    for ref, label in TABLE2_REFS:
        name = eval_name(ref, rules)
        val, test = (
            read_json(out / f"eval_{name}.json"),
            read_json(out / "test" / f"eval_{name}.json"),
        )
        evals["val"][ref], evals["test"][ref] = val, test
        cells = [fmt(s, k) if s else "-" for s in (val, test) for k in ("success", "spl")]
        lines.append(f"| {label} | - | - | " + " | ".join(cells) + " |")
    checks: list[str] = []
    start = evals["val"]["il_explorer_as_exploit_handover_frontier"]
    for seed in (0, 1):
        c_val, b_val = evals["val"].get(("c", seed)), evals["val"].get(("b", seed))
        if c_val and start:
            up = c_val["success"] > start["success"] and c_val["spl"] > start["spl"]
            checks.append(f"(c) seed {seed} above its IL start on val in success and SPL: {up} "
                          f"({c_val['success']:.3f}/{c_val['spl']:.3f} vs {start['success']:.3f}/{start['spl']:.3f})")  # fmt: skip
        if c_val and b_val:
            checks.append(f"(c) seed {seed} above (b) seed {seed} in val success, intervals apart: "
                          f"{above(c_val, b_val, 'success')}")  # fmt: skip
        c_test, b_test = evals["test"].get(("c", seed)), evals["test"].get(("b", seed))
        start_test = evals["test"]["il_explorer_as_exploit_handover_frontier"]
        if c_test and start_test:
            up = c_test["success"] > start_test["success"] and c_test["spl"] > start_test["spl"]
            checks.append(f"(c) seed {seed} above its IL start on test in success and SPL: {up} "
                          f"({c_test['success']:.3f}/{c_test['spl']:.3f} vs "
                          f"{start_test['success']:.3f}/{start_test['spl']:.3f})")  # fmt: skip
        if c_test and b_test:
            checks.append(f"(c) seed {seed} above (b) seed {seed} in test success, intervals apart: "
                          f"{above(c_test, b_test, 'success')}")  # fmt: skip
        for row in ("c", "c spl"):
            r_test = evals["test"].get((row, seed))
            for ref in ("frontier", "frontier_handover_xgx"):
                f_test = evals["test"][ref]
                if r_test and f_test:
                    ok = (
                        r_test["success"] >= f_test["success"]
                        and r_test["spl"] >= 1.1 * f_test["spl"]
                    )
                    checks.append(f"({row}) seed {seed} on test: success >= {ref}'s and SPL >= 1.1x: {ok} "
                                  f"({r_test['success']:.3f}/{r_test['spl']:.3f} vs "
                                  f"{f_test['success']:.3f}/{1.1 * f_test['spl']:.3f})")  # fmt: skip
    lines += ["", *(f"- {c}" for c in checks)] if checks else []
    return lines, data, checks


def main(folder: str) -> None:
    out = Path(folder)
    table: dict[str, dict] = {}
    missing: list[str] = []
    lines = ["| row | frames | success [95% CI] | SPL | %Cov | SCov |", "|---|---|---|---|---|---|"]
    rows: list[tuple[str, str, str | None]] = [(k, label, None) for k, label in IL_ROWS]
    rows += [(f"screen_{k}", f"RL screen, round 1: {k}", f"train_screen_{k}.json") for k in SCREEN]
    rows += [
        (f"screen2_{k}", f"RL screen, round 2: {k}", f"train_screen2_{k}.json") for k in SCREEN2
    ]
    rows += [(f"scale_{k}", f"scaled: {k}", f"scale/{k}/train.json") for k in SCALE]
    rows += [(k, f"hand-over: {label}", None) for k, label, _ in HANDOVER_ROWS]
    fixed_frames = {k: text for k, _, text in HANDOVER_ROWS}
    for key, label, train_file in rows:
        summary = read_json(out / f"eval_{key}.json")
        if summary is None:
            missing.append(key)
            continue
        frames = fixed_frames.get(key, "IL")
        if train_file is not None:
            train = read_json(out / train_file) or {}
            frames = f"{train.get('frames', '?')}"
            sessions = out / Path(train_file).parent / "sessions.jsonl"
            if sessions.exists():  # a scaled run, in pieces
                frames += f" ({pieces_text(sessions)})"
        table[key] = {k: summary.get(k) for k in (*KEYS, *(f"{k}_ci95" for k in KEYS))}
        table[key]["stop_owner"] = summary.get("stop_owner")
        cells = " | ".join(fmt(summary, k) for k in KEYS)
        lines.append(f"| {label} | {frames} | {cells} |")
    il = {k: read_json(out / f"{k}.json") for k, _ in IL_ROWS if k != "il_explorer_as_exploit"}
    lines += ["", "| BC run | target steps | teacher steps | held-out accuracy | frames | seconds |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for key, s in il.items():
        if s is None:
            continue
        final = s.get("final", {})
        lines.append(
            f"| {key} | {s['target_steps']} of {s['train_steps']} | {s['teacher_steps']} | "
            f"{final.get('val_accuracy', float('nan')):.3f} | {s['frames']} | {s['train_seconds']:.0f} |"
        )
    if missing:
        lines += ["", "Not run yet: " + ", ".join(missing)]
    for rules in RULES_TITLE:
        t2_lines, t2, checks = table2(out, rules)
        lines += ["", *t2_lines]
        key = "table2" if rules == "range" else f"table2_{rules}"
        table[key] = {"rows": t2, "checks": checks}
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "table.json").write_text(json.dumps(table, indent=1) + "\n")
    candidates = {f"r1 {k}": out / f"curve_screen_{k}.csv" for k in SCREEN}
    candidates |= {f"r2 {k}": out / f"curve_screen2_{k}.csv" for k in SCREEN2}
    candidates |= {f"scale {k}": out / "scale" / k / "curve.csv" for k in SCALE}
    curves = {k: path for k, path in candidates.items() if path.exists()}
    if curves:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 4, figsize=(18, 7))
        for i, (name, path) in enumerate(curves.items()):
            with path.open() as f:
                data = list(csv.DictReader(f))
            xs = [int(r["frames"]) for r in data]
            for ax, (col, title) in zip(axes.flat, CURVE_KEYS, strict=True):
                if col not in data[0]:
                    continue
                ys = running_mean([float(r[col]) for r in data], WINDOW)
                colour = plt.cm.tab20(i % 20)  # one colour per run in every panel
                ax.plot(xs, ys, label=name, color=colour)
                ax.set_title(title)
                ax.set_xlabel("frames")
        axes.flat[0].legend(fontsize=7)
        fig.suptitle(f"RL fine-tuning curves, running means of {WINDOW} updates")
        fig.tight_layout()
        fig.savefig(out / "curves.png", dpi=90)
    print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/objectnav/stop_owner")
