"""`xgx benchmark objectnav`: the paper's tables on our task, from one resumable command.

It runs, in order, every stage whose output is missing, each as the `xgx` command a user would
type (logged under `runs/benchmark/`), then writes the report:
1. training: the episode files, the frontier demonstrations and behaviour cloning (IL), RL from
   scratch, IL -> RL with PPO and with XGX guidance (`configs/*.yaml`); a finished run is
   skipped, an interrupted one resumes from its checkpoint;
2. evaluation: every method on the same validation episodes (`--episodes`, 400 by default, from
   100 validation houses) with `xgx eval --trace`; an evaluation whose JSON exists is skipped
   (the fine-tuning comparison of `benchmarks/finetune.sh` writes the same files);
3. report: `results/objectnav/benchmark/benchmark.{md,json}` (tables shaped like the paper's
   Tables 1-3, with 95% intervals and frame budgets), `bars.png` (success and SPL per method)
   and `failures.png` (XGX's failures by class, `xgx.eval.failures`).

Methods (all see 128x128 RGB-D; the policies are the cpu preset, 64x64 input):
- RL only: PPO from a fresh policy, sparse success reward (DD-PPO analogue);
- IL only: behaviour cloning on ~2,000 frontier-expert demonstrations (Habitat-Web analogue);
- IL -> RL: PPO fine-tuning of the IL policy (PIRLNav analogue);
- frontier: the classical frontier-exploration expert (privileged map of free space seen so far);
- IL -> RL + decomposition: the same policy with the exploit module at inference;
- XGX: fine-tuned with guidance, the exploit module at inference; with the learned segmenter
  (`results/objectnav/segmenter_rednet_lite_128.pt`) and with ground-truth semantics.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tyro

from xgx.eval import failures

VAL = "data/objectnav/val_g6_100x4.json.gz"
IL_CKPT = "runs/il/cpu_frontier_all/latest.pt"
SEGMENTER = "results/objectnav/segmenter_rednet_lite_128.pt"
FINETUNE = Path("results/objectnav/finetune")


@dataclass(frozen=True)
class Stage:
    """One command, run when `output` does not exist."""

    name: str
    argv: tuple[str, ...]
    output: str
    resume_if: str | None = None
    """when this file exists the command gets --resume (an interrupted training); it is also
    the checkpoint the stage produces, so evaluations of it are redone after it runs"""

    def done(self) -> bool:
        """The output exists and, for an `xgx train --config FILE` stage, holds the frames
        the config asks for (a run stopped early is continued)."""
        out = Path(self.output)
        if not out.exists():
            return False
        if "--config" not in self.argv:
            return True
        import yaml

        config = Path(self.argv[self.argv.index("--config") + 1])
        if not config.exists():
            return True
        wanted = (yaml.safe_load(config.read_text()) or {}).get("total_frames")
        got = json.loads(out.read_text()).get("frames")
        return wanted is None or (got is not None and got >= wanted)


@dataclass(frozen=True)
class Method:
    """One evaluated row."""

    key: str
    label: str
    agent_args: tuple[str, ...]
    result: str
    """the eval JSON (shared with benchmarks/finetune.sh where the row is the same)"""
    out_dir: str
    frames: str
    """training budget as reported"""
    perception: str = "ground truth"


def training_stages() -> list[Stage]:
    demos_data = "data/objectnav/train_demos_g6_520x5.json.gz"
    demos = "runs/demos/frontier_train"
    return [
        Stage(
            "val episodes",
            ("dataset", "make", "--split", "val", "--houses", "100", "--episodes-per-house", "4")
            + ("--out", VAL),
            VAL,
        ),
        Stage(
            "demo episodes",
            ("dataset", "make", "--split", "train", "--houses", "520", "--episodes-per-house", "5")
            + ("--out", demos_data),
            demos_data,
        ),
        Stage(
            "frontier demonstrations",
            ("demos", "--expert", "frontier", "--dataset", demos_data, "--camera", "128")
            + ("--episodes", "2320", "--out-dir", demos, "--jobs", "2"),
            f"{demos}/summary.json",
        ),
        Stage(
            "behaviour cloning",
            ("il", "--demos", demos, "--run-dir", "runs/il/cpu_frontier_all", "--epochs", "10")
            + ("--threads", "2", "--val-fraction", "0"),
            "runs/il/cpu_frontier_all/summary.json",
            resume_if=IL_CKPT,
        ),
        Stage(
            "RL from scratch",
            ("train", "--config", "configs/scratch_ppo.yaml"),
            "runs/train/scratch/summary.json",
            resume_if="runs/train/scratch/latest.pt",
        ),
        Stage(
            "IL -> RL (PPO)",
            ("train", "--config", "configs/finetune_ppo.yaml"),
            "runs/train/ppo/summary.json",
            resume_if="runs/train/ppo/latest.pt",
        ),
        Stage(
            "IL -> RL (XGX)",
            ("train", "--config", "configs/finetune_xgx.yaml"),
            "runs/train/xgx/summary.json",
            resume_if="runs/train/xgx/latest.pt",
        ),
    ]


EXPLOIT_RULES = "paper"
"""The exploit module's rules of every row with one (`xgx.exploit.module.exploit_config`): the
paper's, which every row and its training were measured with; the module's defaults since the
last-mile study (results/objectnav/exploit_v6) would need the rows re-run."""


def _policy(ckpt: str, exploit: bool, segmenter: str | None = None) -> tuple[str, ...]:
    opts = [f"checkpoint={ckpt}", f"exploit={'true' if exploit else 'false'}"]
    if exploit:
        opts.append(f"exploit_rules={EXPLOIT_RULES}")
    if segmenter is not None:
        # the strictest masks measured (docs/perception.md): in whole episodes a false positive
        # anywhere fires the switch, so precision matters more than on last-mile starts
        opts += [f"segmenter={segmenter}", "threshold=0.9", "min_component_pixels=32"]
    return ("--agent", "policy", "--agent-option", *opts)


def rl_frames(run: str) -> str:
    """The RL budget of runs/train/{run} as trained (its summary), else as configured."""
    summary = Path("runs/train", run, "summary.json")
    frames = json.loads(summary.read_text()).get("frames") if summary.exists() else None
    if frames is None:
        return "384k RL frames (configured)"
    return f"{frames / 1000:.0f}k RL frames"


def methods() -> list[Method]:
    bench = "results/objectnav/benchmark"
    ppo, xgx, scratch = (f"runs/train/{k}/latest.pt" for k in ("ppo", "xgx", "scratch"))
    il = "IL: 2,019 demonstrations"
    return [
        Method(
            "rl_scratch",
            "RL only (PPO from scratch)",
            _policy(scratch, False),
            f"{bench}/eval_rl_scratch.json",
            "runs/eval/bench_rl_scratch",
            rl_frames("scratch"),
            "none (no exploit module)",
        ),
        Method(
            "il",
            "IL only (behaviour cloning)",
            _policy(IL_CKPT, False),
            str(FINETUNE / "eval_il_alone.json"),
            "runs/eval/finetune_il_alone",
            il,
            "none (no exploit module)",
        ),
        Method(
            "il_rl",
            "IL -> RL (PPO fine-tuning)",
            _policy(ppo, False),
            str(FINETUNE / "eval_a_ppo.json"),
            "runs/eval/finetune_a_ppo",
            f"{il} + {rl_frames('ppo')}",
            "none (no exploit module)",
        ),
        Method(
            "frontier",
            "frontier exploration (classical)",
            ("--agent", "frontier", "--agent-option", f"exploit_rules={EXPLOIT_RULES}"),
            f"{bench}/eval_frontier.json",
            "runs/eval/bench_frontier",
            "none",
        ),
        Method(
            "il_decomp",
            "IL + decomposition",
            _policy(IL_CKPT, True),
            str(FINETUNE / "eval_il_exploit.json"),
            "runs/eval/finetune_il_exploit",
            il,
        ),
        Method(
            "il_rl_decomp_seg",
            "IL -> RL + decomposition",
            _policy(ppo, True, SEGMENTER),
            f"{bench}/eval_il_rl_decomp_seg.json",
            "runs/eval/bench_il_rl_decomp_seg",
            f"{il} + {rl_frames('ppo')}",
            "learned",
        ),
        Method(
            "il_rl_decomp",
            "IL -> RL + decomposition",
            _policy(ppo, True),
            str(FINETUNE / "eval_b_ppo_exploit.json"),
            "runs/eval/finetune_b_ppo_exploit",
            f"{il} + {rl_frames('ppo')}",
        ),
        Method(
            "xgx_seg",
            "XGX (decomposition + guidance)",
            _policy(xgx, True, SEGMENTER),
            f"{bench}/eval_xgx_seg.json",
            "runs/eval/bench_xgx_seg",
            f"{il} + {rl_frames('xgx')}",
            "learned",
        ),
        Method(
            "xgx",
            "XGX (decomposition + guidance)",
            _policy(xgx, True),
            str(FINETUNE / "eval_c_xgx.json"),
            "runs/eval/finetune_c_xgx",
            f"{il} + {rl_frames('xgx')}",
        ),
    ]


@dataclass
class BenchmarkConfig:
    """Train (or load) and evaluate every method; write the tables."""

    episodes: int = 400
    """validation episodes per method (the first N of the 400-episode file)"""
    out_dir: str = "results/objectnav/benchmark"
    report_only: bool = False
    """only write the report from the evaluations there are"""
    replays: int = 3
    """replay this many XGX episodes into out_dir/replays (a success and failures of distinct
    classes; PNG, and an MP4 for the first failure)"""
    skip: list[str] = field(default_factory=list)
    """method keys not to evaluate (reported as missing)"""
    only: list[str] = field(default_factory=list)
    """evaluate only these method keys, and train nothing (their checkpoints must be final)"""
    progress: bool = True


def run_stage(argv: tuple[str, ...], log: Path) -> None:
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as f:
        f.write(f"$ xgx {' '.join(argv)}\n")
        f.flush()
        proc = subprocess.run([sys.executable, "-m", "xgx.cli", *argv], stdout=f, stderr=f)
    if proc.returncode != 0:
        raise RuntimeError(f"`xgx {' '.join(argv)}` failed (exit {proc.returncode}); see {log}")


def eval_argv(m: Method, episodes: int) -> tuple[str, ...]:
    return ("eval", *m.agent_args, "--dataset", VAL, "--episodes", str(episodes)) + (
        "--camera",
        "128",
        "--no-progress",
        "--out-dir",
        m.out_dir,
        "--json",
        "--trace",
    )


def _slug(name: str) -> str:
    """A file name for a stage: 'IL -> RL (PPO)' -> 'il_rl_ppo'."""
    return "_".join("".join(c if c.isalnum() else " " for c in name.lower()).split())


def run_all(cfg: BenchmarkConfig) -> None:
    """Run the missing stages, then the missing evaluations (see the module docstring)."""
    todo: list[tuple[str, tuple[str, ...], Method | None]] = []
    retrained: set[str] = set()
    for s in training_stages():
        if not cfg.only and not s.done():
            argv = s.argv + (("--resume",) if s.resume_if and Path(s.resume_if).exists() else ())
            todo.append((s.name, argv, None))
            if s.resume_if is not None:
                retrained.add(f"checkpoint={s.resume_if}")
    for m in methods():
        wanted = m.key in cfg.only if cfg.only else m.key not in cfg.skip
        stale = any(arg in retrained for arg in m.agent_args)  # its checkpoint will change
        if wanted and (stale or not Path(m.result).exists()):
            todo.append((f"eval {m.key}", eval_argv(m, cfg.episodes), m))
    for k, (name, argv, method) in enumerate(todo):
        t0 = time.perf_counter()
        if cfg.progress:
            sys.stderr.write(f"[{k + 1}/{len(todo)}] {name}: xgx {' '.join(argv)}\n")
        run_stage(argv, Path("runs/benchmark") / f"{_slug(name)}.log")
        if method is not None:  # the evaluation's summary is the row
            summary = Path(method.out_dir, "summary.json").read_text()
            Path(method.result).parent.mkdir(parents=True, exist_ok=True)
            Path(method.result).write_text(json.dumps(json.loads(summary)) + "\n")
        if cfg.progress:
            sys.stderr.write(f"      done in {time.perf_counter() - t0:.0f} s\n")


# ---------------------------------------------------------------------------------- report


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
        f"on the same validation episodes (`{VAL}`, 100 unseen houses), 128x128 RGB-D;",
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


def main(argv: list[str]) -> int:
    cfg = tyro.cli(BenchmarkConfig, args=argv)
    if not cfg.report_only:
        run_all(cfg)
    report = write_report(cfg)
    if cfg.replays > 0:
        write_replays(cfg)
    sys.stdout.write(json.dumps({k: v["success"] for k, v in report["methods"].items()}) + "\n")
    return 0
