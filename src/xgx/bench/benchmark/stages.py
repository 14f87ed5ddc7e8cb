"""What `xgx benchmark objectnav` trains and evaluates, and running the missing stages.

Each stage is the `xgx` command a user would type; `run_all` runs those whose output is missing
(logged under `runs/benchmark/`). The training budget of each row is read from the run that
trained it (its `summary.json`), never typed in: without the run folder, from the run's
config ("configured") or the copy of its summary committed under `results/` ("recorded").

Two row sets (`MAIN`, `EARLIER`): the main rows evaluate the agents of the STOP-ownership study
(`results/objectnav/stop_owner/`, `benchmarks/stop_owner.sh`) with the exploit module's default
rules (clear-line, `DEFAULT_RULES`); the earlier rows keep the 384k-frame runs this command trains, with the paper's rules.
The study's scaled runs are trained in pieces by `benchmarks/stop_owner.sh scale`, not here: a
row of one counts only once its committed `train.json` says `finished: true` (`unfinished`).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xgx.utils.hashing import file_sha256

VAL = "data/objectnav/val_g6_100x4.json.gz"
CAMERA = "128"
"""the camera of every evaluation (`xgx eval --camera`): 128x128 RGB-D"""
IL_RUN = "runs/il/cpu_frontier_all"
IL_CKPT = f"{IL_RUN}/latest.pt"
IL_SUMMARY_RECORDED = "results/objectnav/il/all_demos/il_summary.json"
"""the IL run's summary as committed by benchmarks/il.sh (`xgx il` output of the same run)"""
SEGMENTER = "results/objectnav/segmenter_rednet_lite_128.pt"
"""the learned segmenter of the main rows: the agents' default"""
SEGMENTER_V1 = "results/objectnav/segmenter_rednet_lite_128_v1.pt"
"""the first segmenter, the earlier rows': a record of then, kept as measured"""
FINETUNE = Path("results/objectnav/finetune")
SCRATCH_RUN, PPO_RUN, XGX_RUN = (f"runs/train/{k}" for k in ("scratch", "ppo", "xgx"))
STOP_OWNER = "results/objectnav/stop_owner"
IL_START = f"{STOP_OWNER}/il_explorer.pt"
"""the scaled runs' IL start as committed (`stop_owner.sh export-il`: the weights of
runs/il/v2_explorer/latest.pt without the optimiser), STOP owned by the explorer"""
IL_START_SUMMARY = f"{STOP_OWNER}/il_explorer.json"
"""the `xgx il` summary of the run it was exported from"""
SCALE_CONFIG = "configs/scale_stop_owner.yaml"
"""the scaled runs' config (`stop_owner.sh scale`): their budget while no train.json says it"""


def scale_checkpoint(name: str) -> str:
    """The committed checkpoint of the scaled run NAME (`stop_owner.sh scale NAME MINUTES`)."""
    return f"{STOP_OWNER}/scale/{name}/latest.pt"


def scale_record(name: str) -> str:
    """Its `xgx train` summary, copied when a piece ends (`frames`, `total_frames`, `finished`)."""
    return f"{STOP_OWNER}/scale/{name}/train.json"


def _read_json(path: Path) -> dict[str, Any] | None:
    """The JSON object in `path`; None when it is missing, empty or unreadable (being written)."""
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def config_frames(config: str | Path) -> int | None:
    """`total_frames` of an `xgx train` config, at its top or in one of its groups
    (`schedule:`); None: no such file or key."""
    import yaml

    if not Path(config).exists():
        return None
    values = yaml.safe_load(Path(config).read_text()) or {}
    groups = [values, *(v for v in values.values() if isinstance(v, dict))]
    return next((g["total_frames"] for g in groups if "total_frames" in g), None)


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
        """`total_frames` of an `xgx train --config FILE` stage's config (`config_frames`);
        None: no such stage, file or key."""
        if "--config" not in self.argv:
            return None
        return config_frames(self.argv[self.argv.index("--config") + 1])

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
    """the eval JSON (shared with benchmarks/finetune.sh or benchmarks/stop_owner.sh where the
    row is the same)"""
    out_dir: str
    frames: str
    """training budget as reported (`il_demonstrations`, `rl_frames`, `scaled_frames`)"""
    perception: str = "ground truth"
    trained_by: str | None = None
    """the train.json of a checkpoint trained outside the benchmark (a scaled run): the row is
    evaluated and reported only once it says `finished: true`"""

    def option(self, name: str) -> str | None:
        """The value of the agent option `name` (`--agent-option name=value`), else None."""
        return next((a.split("=", 1)[1] for a in self.agent_args if a.startswith(f"{name}=")), None)

    @property
    def exploit_rules(self) -> str | None:
        """The exploit module's rules of the row; None: a row without an exploit module."""
        return self.option("exploit_rules")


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


PAPER_RULES = "paper"
"""The exploit module's rules of the earlier rows (`xgx.exploit.module.exploit_config`): the
paper's, which those rows and their trainings were measured with; they keep their own rows."""
DEFAULT_RULES = "clear_line"
"""The rules of the main rows: the module's defaults since the clear-line study
(results/objectnav/clear_line, `xgx.exploit.module.DEFAULT_EXPLOIT_RULES`). The STOP-ownership
study trained with the rules before them ('range') and measured its agents under both;
these rows are its clear-line evaluations (`benchmarks/stop_owner.sh clear-line`)."""


def _policy(
    ckpt: str,
    exploit: bool,
    segmenter: str | None = None,
    rules: str = PAPER_RULES,
    options: tuple[str, ...] = (),
    goal_evidence: bool = False,
) -> tuple[str, ...]:
    """`--agent policy` with the checkpoint, the exploit module on or off, `options` and, with
    the module, its `rules` (and a learned `segmenter`: with `goal_evidence`, as the agent runs
    it by default, goal evidence over frames at the checkpoint's operating point; without, each
    frame's strictest masks, as the earlier rows were measured before goal evidence existed)."""
    opts = [f"checkpoint={ckpt}", f"exploit={'true' if exploit else 'false'}", *options]
    if exploit:
        opts.append(f"exploit_rules={rules}")
    if segmenter is not None:
        opts.append(f"segmenter={segmenter}")
    if segmenter is not None and not goal_evidence:
        # the strictest masks measured (docs/perception.md): in whole episodes a false positive
        # anywhere fires the switch, so precision matters more than on last-mile starts; with
        # goal evidence on these would not act (the agent reads the goal probability instead)
        opts += ["threshold=0.9", "min_component_pixels=32", "goal_evidence=false"]
    return ("--agent", "policy", "--agent-option", *opts)


def _read_key(path: Path, key: str) -> Any:
    return (_read_json(path) or {}).get(key)


def _k_frames(frames: int) -> str:
    return f"{frames / 1000:,.0f}k RL frames"


def rl_frames(run_dir: str) -> str:
    """The RL budget of `run_dir` as trained (its summary), else as its config asks."""
    stage = next(s for s in training_stages() if s.output == f"{run_dir}/summary.json")
    frames = _read_key(Path(stage.output), "frames")
    if frames is not None:
        return _k_frames(frames)
    configured = stage.configured_frames()
    if configured is not None:
        return f"{_k_frames(configured)} (configured)"
    return "RL frames unknown (no run summary or config)"


def scaled_frames(name: str) -> str:
    """The RL budget of the scaled run NAME as its train.json records it (`frames`; while it
    is unfinished, of its `total_frames`), else as its config asks."""
    record = _read_json(Path(scale_record(name))) or {}
    frames = record.get("frames")
    total = record.get("total_frames") or config_frames(SCALE_CONFIG)
    if frames is None:
        if total is None:
            return "RL frames unknown (no train.json or config)"
        return f"{_k_frames(total)} (configured)"
    if record.get("finished") is True:
        return _k_frames(frames)
    of = f" of {total / 1000:,.0f}k" if total else ""
    return f"{frames / 1000:,.0f}k{of} RL frames (unfinished)"


def unfinished(m: Method) -> str | None:
    """Why the row's checkpoint is not final yet ("training unfinished: F of T frames"), else
    None. Only a row trained outside the benchmark (`Method.trained_by`) can be unfinished:
    its train.json missing, unreadable or not `finished: true`."""
    if m.trained_by is None:
        return None
    path = Path(m.trained_by)
    record = _read_json(path)
    if record is None:
        return f"training unfinished: {path} {'unreadable' if path.exists() else 'missing'}"
    if record.get("finished") is True:
        return None
    total = record.get("total_frames") or config_frames(SCALE_CONFIG)
    return f"training unfinished: {record.get('frames', 0):,} of " + (
        f"{total:,} frames" if total else "? frames"
    )


def result_problem(m: Method) -> str | None:
    """Why the row has no result to report, else None: its training is unfinished, its eval
    JSON is missing, or that JSON records other exploit rules, (a row trained outside the
    benchmark) another checkpoint than the row's, or (a learned-segmenter row) another segmenter
    file than today's."""
    why = unfinished(m)
    if why is not None:
        return why
    s = _read_json(Path(m.result))
    if s is None:
        return f"not evaluated yet (no {m.result})"
    rules = s.get("exploit_rules")  # absent from evaluations older than the field
    if m.exploit_rules is not None and rules not in (None, m.exploit_rules):
        return f"{m.result} was made with exploit_rules={rules}, the row's are {m.exploit_rules}"
    ckpt = m.option("checkpoint")
    if m.trained_by is not None and ckpt is not None and s.get("checkpoint_sha256") is not None:
        if not Path(ckpt).exists():
            return f"no checkpoint {ckpt}"
        if s["checkpoint_sha256"] != file_sha256(ckpt):
            return f"{m.result} is of another checkpoint than {ckpt} (an earlier piece)"
    seg, recorded = m.option("segmenter"), s.get("segmenter_sha256")
    learned = seg is not None and seg.endswith(".pt") and Path(seg).exists()
    # a re-exported segmenter keeps its path: only the hash tells the rows apart (an evaluation
    # older than the record passes, as one without a checkpoint hash does)
    if learned and recorded is not None and recorded != file_sha256(str(seg)):
        return f"{m.result} is not of today's {seg} (segmenter_sha256)"
    return None


def il_demonstrations(
    summaries: tuple[tuple[str, str], ...] = (
        (f"{IL_RUN}/summary.json", ""),
        (IL_SUMMARY_RECORDED, " (recorded)"),
    ),
) -> str:
    """The IL budget: the demonstrations behaviour cloning trained on (`train_episodes` of the
    first of `summaries` that has it, with its note; by default the earlier IL run's summary,
    else its copy under results/, `IL_SUMMARY_RECORDED`)."""
    for path, note in summaries:
        n = _read_key(Path(path), "train_episodes")
        if n is not None:
            return f"IL: {n:,} demonstrations{note}"
    return "IL: demonstrations unknown (no run summary)"


EARLIER: tuple[str, ...] = (
    "rl_scratch",
    "il",
    "il_rl",
    "frontier",
    "il_decomp",
    "il_rl_decomp_seg",
    "il_rl_decomp",
    "xgx_seg",
    "xgx",
)
"""The earlier rows, the benchmark's first: the paper's exploit rules, STOP owned by the
explorer, the 384k-frame runs this command trains (`training_stages`). Their keys name the
paper's rows in `MAIN`."""
MAIN: dict[str, str] = {
    "rl_scratch": "rl_scratch",
    "il": "il",
    "il_rl": "scale_a",
    "frontier": "frontier_default",
    "il_decomp": "il_decomp_default",
    "il_rl_decomp_seg": "scale_b_seg",
    "il_rl_decomp": "scale_b",
    "xgx_seg": "scale_c_seg",
    "xgx": "scale_c",
    "xgx_paper": "scale_c_paper",
}
"""The main rows: the paper's row (by the key of our earlier row of it) -> ours, the agents of
the STOP-ownership study with the exploit module's default rules and each agent's default
hand-over; RL from scratch and IL alone (no exploit module) are the earlier rows. XGX is row
(c); `xgx_paper`, row (c'), is XGX as the paper has it (the explorer may STOP)."""


NO_EXPLOIT = "none (no exploit module)"
"""the goal perception of a row without an exploit module"""


def methods() -> list[Method]:
    bench = "results/objectnav/benchmark"
    ppo, xgx, scratch = (f"{r}/latest.pt" for r in (PPO_RUN, XGX_RUN, SCRATCH_RUN))
    il = il_demonstrations()
    il_ppo, il_xgx = f"{il} + {rl_frames(PPO_RUN)}", f"{il} + {rl_frames(XGX_RUN)}"
    no_exploit = NO_EXPLOIT
    earlier = [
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
            "IL -> RL (PPO fine-tuning), earlier 384k run",
            _policy(ppo, False),
            str(FINETUNE / "eval_a_ppo.json"),
            "runs/eval/finetune_a_ppo",
            il_ppo,
            no_exploit,
        ),
        Method(
            "frontier",
            "frontier exploration (classical), paper's rules",
            ("--agent", "frontier", "--agent-option", f"exploit_rules={PAPER_RULES}"),
            f"{bench}/eval_frontier.json",
            "runs/eval/bench_frontier",
            "none",
        ),
        Method(
            "il_decomp",
            "IL + decomposition, paper's rules",
            _policy(IL_CKPT, True),
            str(FINETUNE / "eval_il_exploit.json"),
            "runs/eval/finetune_il_exploit",
            il,
        ),
        Method(
            "il_rl_decomp_seg",
            "IL -> RL + decomposition, earlier 384k run, paper's rules",
            _policy(ppo, True, SEGMENTER_V1),
            f"{bench}/eval_il_rl_decomp_seg.json",
            "runs/eval/bench_il_rl_decomp_seg",
            il_ppo,
            "learned",
        ),
        Method(
            "il_rl_decomp",
            "IL -> RL + decomposition, earlier 384k run, paper's rules",
            _policy(ppo, True),
            str(FINETUNE / "eval_b_ppo_exploit.json"),
            "runs/eval/finetune_b_ppo_exploit",
            il_ppo,
        ),
        Method(
            "xgx_seg",
            "XGX (decomposition + guidance), earlier 384k run, paper's rules",
            _policy(xgx, True, SEGMENTER_V1),
            f"{bench}/eval_xgx_seg.json",
            "runs/eval/bench_xgx_seg",
            il_xgx,
            "learned",
        ),
        Method(
            "xgx",
            "XGX (decomposition + guidance), earlier 384k run, paper's rules",
            _policy(xgx, True),
            str(FINETUNE / "eval_c_xgx.json"),
            "runs/eval/finetune_c_xgx",
            il_xgx,
        ),
    ]
    return earlier + main_methods()


def main_methods() -> list[Method]:
    """The main rows but RL from scratch and IL alone (`MAIN`): the shared evaluations of
    benchmarks/stop_owner.sh (out dirs runs/eval/stop_owner_val400_NAME) and, for the scaled
    runs with the learned segmenter, the benchmark's own."""
    bench, so = "results/objectnav/benchmark", STOP_OWNER
    start = il_demonstrations(((IL_START_SUMMARY, ""),))
    rows = []
    scaled = (
        # key, scaled run, label, exploit module, segmenter
        ("scale_a", "ppo_explorer_s0", "IL -> RL (PPO fine-tuning)", False, False),
        ("scale_b_seg", "ppo_explorer_s0", "IL -> RL + decomposition", True, True),
        ("scale_b", "ppo_explorer_s0", "IL -> RL + decomposition", True, False),
        ("scale_c_seg", "xgx_exploit_behaviour_s0", "XGX (decomposition + guidance)", True, True),
        ("scale_c", "xgx_exploit_behaviour_s0", "XGX (decomposition + guidance)", True, False),
        (
            "scale_c_paper",
            "xgx_explorer_executed_s0",
            "XGX as the paper has it (the explorer may STOP, executed ratio)",
            True,
            False,
        ),
    )
    for key, name, label, exploit, seg in scaled:
        if seg:  # the benchmark's own rows: stop_owner.sh has no learned-segmenter evaluation
            result, out_dir = f"{bench}/eval_{key}.json", f"runs/eval/bench_{key}"
        else:  # stop_owner.sh eval-scale NAME val clear_line (or, without: eval_scale_NAME_noexploit)
            row = f"scale_{name}" + (f"_{DEFAULT_RULES}" if exploit else "_noexploit")
            result, out_dir = f"{so}/eval_{row}.json", f"runs/eval/stop_owner_val400_{row}"
        rows.append(
            Method(
                key,
                label,
                _policy(
                    scale_checkpoint(name),
                    exploit,
                    SEGMENTER if seg else None,
                    DEFAULT_RULES,
                    goal_evidence=True,
                ),
                result,
                out_dir,
                f"{start} + {scaled_frames(name)}",
                "learned" if seg else "ground truth" if exploit else NO_EXPLOIT,
                trained_by=scale_record(name),
            )
        )
    handover = "il_explorer_as_exploit_handover_frontier"
    return [
        Method(
            "frontier_default",
            "frontier exploration (classical)",
            ("--agent", "frontier", "--agent-option", f"exploit_rules={DEFAULT_RULES}"),
            f"{so}/eval_frontier_{DEFAULT_RULES}.json",
            f"runs/eval/stop_owner_val400_frontier_{DEFAULT_RULES}",
            "none",
        ),
        Method(
            "il_decomp_default",
            "IL + decomposition",
            # the RL start converted: only the exploit module stops, with the expert's hand-over
            _policy(
                IL_START,
                True,
                rules=DEFAULT_RULES,
                options=("stop_owner=exploit", "convert_stop=true", "handover=frontier"),
            ),
            f"{so}/eval_{handover}_{DEFAULT_RULES}.json",
            f"runs/eval/stop_owner_val400_{handover}_{DEFAULT_RULES}",
            start,
        ),
        *rows,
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
    jobs: int = 1
    """worker processes of each evaluation (`xgx eval --jobs`: the same episodes, records and
    summary as one process, in less wall time on several cores)"""
    progress: bool = True


def run_stage(argv: tuple[str, ...], log: Path) -> None:
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as f:
        f.write(f"$ xgx {' '.join(argv)}\n")
        f.flush()
        proc = subprocess.run([sys.executable, "-m", "xgx.cli", *argv], stdout=f, stderr=f)
    if proc.returncode != 0:
        raise RuntimeError(f"`xgx {' '.join(argv)}` failed (exit {proc.returncode}); see {log}")


def eval_argv(m: Method, episodes: int, jobs: int = 1) -> tuple[str, ...]:
    return ("eval", *m.agent_args, "--dataset", VAL, "--episodes", str(episodes)) + (
        "--jobs",
        str(jobs),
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
    """Run the missing stages, then the missing evaluations (see `xgx.bench.benchmark`); a row
    whose checkpoint is not final (`unfinished`) is never evaluated."""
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
        if not (m.key in cfg.only if cfg.only else m.key not in cfg.skip):
            continue
        why = unfinished(m)
        if why is not None:
            if cfg.progress:
                sys.stderr.write(f"not evaluating {m.key}: {why}\n")
            continue
        stale = any(arg in retrained for arg in m.agent_args)  # its checkpoint will change
        if stale or result_problem(m) is not None:
            todo.append((f"eval {m.key}", eval_argv(m, cfg.episodes, cfg.jobs), m))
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
