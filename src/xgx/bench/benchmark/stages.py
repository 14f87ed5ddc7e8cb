"""What `xgx benchmark objectnav` trains and evaluates, and running the missing stages.

Each stage is the `xgx` command a user would type; `run_all` runs those whose output is missing
(logged under `runs/benchmark/`). The training budget of each row is read from the run that
trained it (its `summary.json`), never typed in: without the run folder, from the run's
config ("configured") or the copy of its summary committed under `results/` ("recorded").
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

VAL = "data/objectnav/val_g6_100x4.json.gz"
CAMERA = "128"
"""the camera of every evaluation (`xgx eval --camera`): 128x128 RGB-D"""
IL_RUN = "runs/il/cpu_frontier_all"
IL_CKPT = f"{IL_RUN}/latest.pt"
IL_SUMMARY_RECORDED = "results/objectnav/il/all_demos/il_summary.json"
"""the IL run's summary as committed by benchmarks/il.sh (`xgx il` output of the same run)"""
SEGMENTER = "results/objectnav/segmenter_rednet_lite_128.pt"
FINETUNE = Path("results/objectnav/finetune")
SCRATCH_RUN, PPO_RUN, XGX_RUN = (f"runs/train/{k}" for k in ("scratch", "ppo", "xgx"))


@dataclass(frozen=True)
class Stage:
    """One command, run when `output` does not exist."""

    name: str
    argv: tuple[str, ...]
    output: str
    resume_if: str | None = None
    """when this file exists the command gets --resume (an interrupted training); it is also
    the checkpoint the stage produces, so evaluations of it are redone after it runs"""

    def configured_frames(self) -> int | None:
        """`total_frames` of an `xgx train --config FILE` stage's config, at its top or in one
        of its groups (`schedule:`); None: no such stage, file or key."""
        if "--config" not in self.argv:
            return None
        import yaml

        config = Path(self.argv[self.argv.index("--config") + 1])
        if not config.exists():
            return None
        values = yaml.safe_load(config.read_text()) or {}
        groups = [values, *(v for v in values.values() if isinstance(v, dict))]
        return next((g["total_frames"] for g in groups if "total_frames" in g), None)

    def done(self) -> bool:
        """The output exists and, for an `xgx train --config FILE` stage, holds the frames
        the config asks for (a run stopped early is continued)."""
        out = Path(self.output)
        if not out.exists():
            return False
        wanted = self.configured_frames()
        got = json.loads(out.read_text()).get("frames") if wanted is not None else None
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
    """training budget as reported (`il_demonstrations`, `rl_frames`)"""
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
            ("demos", "--expert", "frontier", "--dataset", demos_data, "--camera", CAMERA)
            + ("--episodes", "2320", "--out-dir", demos, "--jobs", "2"),
            f"{demos}/summary.json",
        ),
        Stage(
            "behaviour cloning",
            ("il", "--demos", demos, "--run-dir", IL_RUN, "--epochs", "10")
            + ("--threads", "2", "--val-fraction", "0"),
            f"{IL_RUN}/summary.json",
            resume_if=IL_CKPT,
        ),
        Stage(
            "RL from scratch",
            ("train", "--config", "configs/scratch_ppo.yaml"),
            f"{SCRATCH_RUN}/summary.json",
            resume_if=f"{SCRATCH_RUN}/latest.pt",
        ),
        Stage(
            "IL -> RL (PPO)",
            ("train", "--config", "configs/finetune_ppo.yaml"),
            f"{PPO_RUN}/summary.json",
            resume_if=f"{PPO_RUN}/latest.pt",
        ),
        Stage(
            "IL -> RL (XGX)",
            ("train", "--config", "configs/finetune_xgx.yaml"),
            f"{XGX_RUN}/summary.json",
            resume_if=f"{XGX_RUN}/latest.pt",
        ),
    ]


def val_houses() -> str:
    """How many houses the validation episodes come from (the `--houses` of their stage)."""
    argv = next(s.argv for s in training_stages() if s.output == VAL)
    return argv[argv.index("--houses") + 1]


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


def _read_key(path: Path, key: str) -> int | None:
    return json.loads(path.read_text()).get(key) if path.exists() else None


def rl_frames(run_dir: str) -> str:
    """The RL budget of `run_dir` as trained (its summary), else as its config asks."""
    stage = next(s for s in training_stages() if s.output == f"{run_dir}/summary.json")
    frames = _read_key(Path(stage.output), "frames")
    if frames is not None:
        return f"{frames / 1000:.0f}k RL frames"
    configured = stage.configured_frames()
    if configured is not None:
        return f"{configured / 1000:.0f}k RL frames (configured)"
    return "RL frames unknown (no run summary or config)"


def il_demonstrations() -> str:
    """The IL budget: the demonstrations behaviour cloning trained on (`train_episodes` of the
    IL run's summary), else of its copy under results/ (`IL_SUMMARY_RECORDED`)."""
    for path, note in (
        (Path(IL_RUN, "summary.json"), ""),
        (Path(IL_SUMMARY_RECORDED), " (recorded)"),
    ):
        n = _read_key(path, "train_episodes")
        if n is not None:
            return f"IL: {n:,} demonstrations{note}"
    return "IL: demonstrations unknown (no run summary)"


def methods() -> list[Method]:
    bench = "results/objectnav/benchmark"
    ppo, xgx, scratch = (f"{r}/latest.pt" for r in (PPO_RUN, XGX_RUN, SCRATCH_RUN))
    il = il_demonstrations()
    il_ppo, il_xgx = f"{il} + {rl_frames(PPO_RUN)}", f"{il} + {rl_frames(XGX_RUN)}"
    no_exploit = "none (no exploit module)"
    return [
        Method(
            "rl_scratch",
            "RL only (PPO from scratch)",
            _policy(scratch, False),
            f"{bench}/eval_rl_scratch.json",
            "runs/eval/bench_rl_scratch",
            rl_frames(SCRATCH_RUN),
            no_exploit,
        ),
        Method(
            "il",
            "IL only (behaviour cloning)",
            _policy(IL_CKPT, False),
            str(FINETUNE / "eval_il_alone.json"),
            "runs/eval/finetune_il_alone",
            il,
            no_exploit,
        ),
        Method(
            "il_rl",
            "IL -> RL (PPO fine-tuning)",
            _policy(ppo, False),
            str(FINETUNE / "eval_a_ppo.json"),
            "runs/eval/finetune_a_ppo",
            il_ppo,
            no_exploit,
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
            il_ppo,
            "learned",
        ),
        Method(
            "il_rl_decomp",
            "IL -> RL + decomposition",
            _policy(ppo, True),
            str(FINETUNE / "eval_b_ppo_exploit.json"),
            "runs/eval/finetune_b_ppo_exploit",
            il_ppo,
        ),
        Method(
            "xgx_seg",
            "XGX (decomposition + guidance)",
            _policy(xgx, True, SEGMENTER),
            f"{bench}/eval_xgx_seg.json",
            "runs/eval/bench_xgx_seg",
            il_xgx,
            "learned",
        ),
        Method(
            "xgx",
            "XGX (decomposition + guidance)",
            _policy(xgx, True),
            str(FINETUNE / "eval_c_xgx.json"),
            "runs/eval/finetune_c_xgx",
            il_xgx,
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
        CAMERA,
        "--no-progress",
        "--overwrite",  # the row is (re-)made: a stale or interrupted folder is replaced
        "--out-dir",
        m.out_dir,
        "--json",
        "--trace",
    )


def _slug(name: str) -> str:
    """A file name for a stage: 'IL -> RL (PPO)' -> 'il_rl_ppo'."""
    return "_".join("".join(c if c.isalnum() else " " for c in name.lower()).split())


def run_all(cfg: BenchmarkConfig) -> None:
    """Run the missing stages, then the missing evaluations (see `xgx.bench.benchmark`)."""
    todo: list[tuple[str, tuple[str, ...], Method | None]] = []
    retrained: set[str] = set()
    for s in training_stages():
        if not cfg.only and not s.done():
            # a training always gets --resume: it continues its checkpoint, or starts fresh in
            # a folder that has none yet (one interrupted before its first checkpoint)
            argv = s.argv + (("--resume",) if s.resume_if else ())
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
