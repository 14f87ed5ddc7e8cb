"""Table and training curves of the fine-tuning comparison (issue 6), from benchmarks/finetune.sh.

Usage: python benchmarks/finetune_report.py results/objectnav/finetune
Reads eval_*.json (xgx eval summaries) and curve_{ppo,xgx}.csv; writes table.md, table.json and
curves.png in the same folder.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

ROWS = [
    ("il_alone", "IL alone (start point)"),
    ("il_exploit", "IL + exploit module at inference (start point)"),
    ("a_ppo", "(a) IL -> RL with PPO"),
    ("b_ppo_exploit", "(b) (a) + exploit module at inference (decomposition)"),
    ("c_xgx", "(c) XGX: decomposition + guidance"),
    ("il_exploit_nostop", "IL + exploit module, STOP left to it (start point)"),
    ("b_ppo_exploit_nostop", "(b) with STOP left to the exploit module"),
    ("c_xgx_nostop", "(c) with STOP left to the exploit module"),
]
KEYS = ("success", "spl", "coverage", "scov")
WINDOW = 10
"""updates in the curves' running mean: each update ends only a few episodes"""


def fmt(summary: dict, key: str) -> str:
    if key not in summary:
        return "-"
    lo, hi = summary[f"{key}_ci95"]
    return f"{summary[key]:.3f} [{lo:.3f}, {hi:.3f}]"


def main(folder: str) -> None:
    out = Path(folder)
    table = {}
    lines = [
        "| method | episodes | success | SPL | %Cov | SCov |",
        "|---|---|---|---|---|---|",
    ]
    for name, label in ROWS:
        path = out / f"eval_{name}.json"
        if not path.exists():
            continue
        s = json.loads(path.read_text())
        table[name] = {k: s.get(k) for k in KEYS} | {f"{k}_ci95": s.get(f"{k}_ci95") for k in KEYS}
        table[name]["episodes"] = s["episodes"]
        table[name]["command"] = s["command"]
        lines.append(f"| {label} | {s['episodes']} | " + " | ".join(fmt(s, k) for k in KEYS) + " |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "table.json").write_text(json.dumps(table, indent=2) + "\n")
    curves = {}
    for mode in ("ppo", "xgx"):
        path = out / f"curve_{mode}.csv"
        if path.exists():
            with path.open() as f:
                curves[mode] = list(csv.DictReader(f))
    if curves:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 4, figsize=(19, 4))
        for mode, rows in curves.items():
            frames = [float(r["frames"]) / 1e3 for r in rows]
            keys = ("episode_success", "episode_spl", "teacher_fraction", "entropy")
            for ax, key in zip(axes, keys, strict=True):
                values = [
                    float(r[key]) if r[key] not in ("", "nan") else float("nan") for r in rows
                ]
                windows = [values[max(0, i - WINDOW + 1) : i + 1] for i in range(len(values))]
                smooth = [
                    sum(v for v in w if v == v) / max(1, sum(1 for v in w if v == v))
                    for w in windows
                ]
                ax.plot(frames, smooth, label=mode)
                what = "per update" if key == "entropy" else "training episodes"
                ax.set_title(f"{key} ({what}, running mean of {WINDOW} updates)", fontsize=9)
        for ax in axes:
            ax.set_xlabel("frames (thousands)")
            ax.grid(alpha=0.3)
            ax.legend()
        fig.tight_layout()
        fig.savefig(out / "curves.png", dpi=110)
    print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/objectnav/finetune")
