"""Choose the learned segmenter's operating point on whole episodes in training houses (issue 18).

The operating point is what an agent runs the segmenter with: the labels' `threshold` and
`min_component_pixels` (`xgx.perception.segmenter.LearnedSegmenter`), the goal evidence's
`goal_evidence`, `confirm_frames`, `confirm_probability` and `verify_steps` (the nearer look at
an unconfirmed candidate, `xgx.exploit.evidence`, `xgx.agents.composite`) and the exploit
module's `goal_erode_px` (goal pixels at least this far inside the mask). The
thresholds measured so far (`benchmarks/segmenter.sh thresholds`) came from last-mile starts,
which face the goal from 1.2-2.5 m: they never show what costs most in whole episodes, a false
goal far from the real one that fires the switch. Here every point of `grid()` runs the shipped
agent (`xgx eval --agent policy`, the exploit module on, `POLICY`) with the segmenter on whole
episodes of training houses, and the best point by `CRITERION` (exact ties: `TIES`) is chosen;
`--write` records it in the segmenter checkpoint (`write_operating_point`: the weights are
untouched), where `--agent policy` takes it by default (an explicit option still wins).

Episodes (`DATASET`, made on first use by `dataset_command()`): 2 in each of the 50 training
houses 900000-900049. Every training house used so far has a seed below 520: the
demonstrations (data/objectnav/train_demos_g6_520x5.json.gz, houses 0-519), the RL runs (the
train split's default file, houses 0-99), the stop-distance calibration (0-99), the segmenters'
frames (0-99 and 0-499). Each of them grows from seed 0, so a range at the top of the train
split's seeds (0-999999; validation starts at 1000000) stays clear of them as they grow. The
sweep refuses a dataset with a house outside the train split, or one in the segmenter's recorded
frames or in any file of `OTHER_TRAINING_DATA` that exists (`held_out_problems`).

Grid (18 points, `grid()`, today's defaults first): with the goal evidence, `confirm_frames`
1, 2, 3, 4 x `confirm_probability` 0.8, 0.9, 0.97 (threshold 0.5, no region filter); without it,
`threshold` 0.5, 0.7, 0.9 x `min_component_pixels` 0, 32 (the evidence's settings at their
defaults). The labels' two settings matter only without the evidence: with it the agent reads
the goal probability, not the labels (`CompositeAgent.confirmed_goal_mask`), so crossing all
four would run the same agent four times over. All 18 at `goal_erode_px` 0 (the module's
default); then the best of them (`choose`) again at `GOAL_ERODE_PX` 1, 2 and 3: 21 points. The
erosion acts on another failure than the evidence: a learned mask's outline on the floor or
wall around the goal pulls the goal's box towards the agent and its STOP short of the success
radius (`exploit_stopped_out_of_range`, most of the learned rows' failures at 0), while the
evidence settings act on false goals. So it is swept at the evidence's best, not crossed with it.
Then, if the best so far reads the evidence, it again at `VERIFY_STEPS` 5, 10 and 20 (a nearer
look at a candidate that one frame saw, within the switch distance); if a look wins, the
evidence's points that confirm more strictly than the best (as many frames or more, as high a
probability or higher: `stricter`) again at that look and erosion: a look makes a stricter
confirmation cheaper, so the evidence's best without one need not be its best with one (35
points at most; 29 from evidence over 3 frames at 0.8).

Each point is one `xgx eval` (a subprocess, `--jobs` workers, every setting given explicitly,
so a checkpoint's recorded point never enters) in its own folder under `--runs`, resumed with
`--resume`: an interrupted sweep continues where it stopped, a finished point costs a start.
Writes `OUT` (every point's success, SPL and stops at a wrong object with 95% intervals, from
the evaluations' summaries) and prints it as JSON.

    .venv/bin/python benchmarks/segmenter_operating_point.py [--segmenter PT] [--policy PT] \
        [--dataset FILE] [--jobs 2] [--write]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shlex
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

FIRST_HOUSE = 900_000
HOUSES, EPISODES_PER_HOUSE = 50, 2
DATASET = "data/objectnav/train_oppoint_g6_50x2.json.gz"
CONFIRM_FIRST_HOUSE, CONFIRM_HOUSES = 900_050, 150
CONFIRM_DATASET = "data/objectnav/train_lookcheck_g6_150x2.json.gz"
"""the confirmation's episodes (module docstring); `benchmarks/segmenter.sh look-check` made and
used them first, to see whether the nearer look costs whole episodes anything"""
SEGMENTER = "results/objectnav/segmenter_rednet_lite_128.pt"
POLICY = "results/objectnav/xgx_cpu.pt"
OUT = "results/objectnav/segmenter_operating_point.json"
RUNS = "runs/segmenter_operating_point"
OTHER_TRAINING_DATA = (
    "data/objectnav/train_demos_g6_520x5.json.gz",  # the demonstrations (xgx il)
    "data/objectnav/train_g6_100x10.json.gz",  # the train split's default file (xgx train)
    "data/objectnav/train_lastmile_g6_500.json.gz",  # the stop-distance calibration
)
"""episode files of training houses that trained or tuned something: held out of the sweep"""

CRITERION = "success, then SPL"
TIES = "fewer stops at a wrong object, then the earlier point of the grid (today's defaults first)"

CONFIRM_FRAMES = (1, 2, 3, 4)
CONFIRM_PROBABILITIES = (0.8, 0.9, 0.97)
THRESHOLDS = (0.5, 0.7, 0.9)
MIN_COMPONENT_PIXELS = (0, 32)
GOAL_ERODE_PX = (0, 1, 2, 3)
"""`goal_erode_px` of the second stage (the grid's own is the first, 0)"""
VERIFY_STEPS = (0, 5, 10, 20)
"""`verify_steps` of the third stage (the grid's own is the first, 0: no nearer look)"""

XGX = str(Path(sys.executable).with_name("xgx"))

Runner = Callable[[list[str]], dict[str, Any]]
"""`xgx eval` arguments -> the evaluation's summary (`xgx_eval`; a fake one in the tests)"""


@dataclass(frozen=True)
class Point:
    """One operating point: the settings of `xgx.perception.segmenter.OPERATING_POINT_SETTINGS`."""

    threshold: float
    min_component_pixels: int
    goal_evidence: bool
    confirm_frames: int
    confirm_probability: float
    verify_steps: int
    goal_erode_px: int

    @property
    def name(self) -> str:
        """Its folder under `--runs`."""
        erode = f"_erode{self.goal_erode_px}" if self.goal_erode_px else ""
        verify = f"_verify{self.verify_steps}" if self.verify_steps else ""
        if self.goal_evidence:
            f, p = self.confirm_frames, self.confirm_probability
            return f"evidence_f{f}_p{p:g}{verify}{erode}"
        return f"labels_t{self.threshold:g}_min{self.min_component_pixels}{erode}"

    def settings(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def agent_options(self) -> list[str]:
        """Every setting as an explicit `--agent-option` (so none comes from the checkpoint)."""
        return [
            f"{k}={str(v).lower() if isinstance(v, bool) else v}"
            for k, v in self.settings().items()
        ]


def today() -> Point:
    """The settings of a checkpoint without an operating point (`LABEL_DEFAULTS`, the goal
    evidence's and the exploit module's defaults)."""
    from xgx.exploit.evidence import EvidenceConfig
    from xgx.exploit.module import ExploitConfig
    from xgx.perception.segmenter import LABEL_DEFAULTS

    evidence = EvidenceConfig()
    return Point(
        float(LABEL_DEFAULTS["threshold"]),
        int(LABEL_DEFAULTS["min_component_pixels"]),
        evidence.goal_evidence,
        evidence.confirm_frames,
        evidence.confirm_probability,
        evidence.verify_steps,
        ExploitConfig().goal_erode_px,
    )


def evidence_grid(base: Point) -> list[Point]:
    """`base` at every `confirm_frames` x `confirm_probability` of the grid, with the evidence."""
    return [
        dataclasses.replace(base, goal_evidence=True, confirm_frames=f, confirm_probability=p)
        for f in CONFIRM_FRAMES
        for p in CONFIRM_PROBABILITIES
    ]


def stricter(points: Iterable[Point], than: Point) -> list[Point]:
    """The points of `points` that confirm at least as strictly as `than` (as many frames or
    more, and as high a probability or higher), `than` itself excluded."""
    return [
        p
        for p in points
        if p != than
        and p.confirm_frames >= than.confirm_frames
        and p.confirm_probability >= than.confirm_probability
    ]


def grid() -> list[Point]:
    """The first stage's points (module docstring), today's defaults first."""
    base = today()
    evidence = evidence_grid(base)
    labels = [
        dataclasses.replace(base, goal_evidence=False, threshold=t, min_component_pixels=m)
        for t in THRESHOLDS
        for m in MIN_COMPONENT_PIXELS
    ]
    return [base, *(p for p in [*evidence, *labels] if p != base)]


@dataclass(frozen=True)
class Setup:
    """What every point is evaluated with."""

    segmenter: str = SEGMENTER
    policy: str = POLICY
    dataset: str = DATASET
    episodes: int | None = None
    camera: str = "128"
    seed: int = 0
    jobs: int = 1
    runs: str = RUNS


def eval_argv(point: Point, setup: Setup) -> list[str]:
    """The `xgx eval` arguments of `point` (without `--json`, which the runner adds)."""
    argv = [
        "--agent",
        "policy",
        "--agent-option",
        f"checkpoint={setup.policy}",
        "exploit=true",
        f"segmenter={setup.segmenter}",
        *point.agent_options(),
        "--dataset",
        setup.dataset,
        "--camera",
        setup.camera,
        "--seed",
        str(setup.seed),
        "--jobs",
        str(setup.jobs),
        "--no-progress",
        "--resume",
        "--out-dir",
        f"{setup.runs}/{point.name}",
    ]
    if setup.episodes is not None:
        argv += ["--episodes", str(setup.episodes)]
    return argv


def xgx_eval(argv: list[str]) -> dict[str, Any]:
    """`xgx eval ARGV --json` in a subprocess (stderr passed through); its summary."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run(
        [XGX, "eval", *argv, "--json"], stdout=subprocess.PIPE, text=True, check=True, env=env
    )
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def row_of(point: Point, summary: Mapping[str, Any]) -> dict[str, Any]:
    """One point's row of `OUT`, from its evaluation's summary."""
    from xgx.task import metrics

    n = int(summary["episodes"])
    wrong = int((summary.get("failures") or {}).get("stopped_at_wrong_object", 0))
    rate, lo, hi = metrics.wilson_ci95(wrong, n)
    return {
        "name": point.name,
        **point.settings(),
        "episodes": n,
        "success": float(summary["success"]),
        "success_ci95": list(summary["success_ci95"]),
        "spl": float(summary["spl"]),
        "spl_ci95": list(summary["spl_ci95"]),
        "stopped_at_wrong_object": wrong,
        "stopped_at_wrong_object_rate": rate,
        "stopped_at_wrong_object_rate_ci95": [lo, hi],
        "failures": dict(summary.get("failures") or {}),
        "out_dir": summary.get("out_dir"),
        "command": summary.get("command"),
    }


def evaluate_point(point: Point, setup: Setup, runner: Runner = xgx_eval) -> dict[str, Any]:
    """Evaluate one point with `runner`; its row (`row_of`)."""
    return row_of(point, runner(eval_argv(point, setup)))


def choose(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The best row by `CRITERION`, exact ties broken as `TIES` says (rows in grid order)."""
    if not rows:
        raise ValueError("no point to choose from")
    ranked = max(
        enumerate(rows),
        key=lambda ir: (ir[1]["success"], ir[1]["spl"], -ir[1]["stopped_at_wrong_object"], -ir[0]),
    )
    return ranked[1]


def operating_point(
    chosen: Mapping[str, Any], chosen_on: Mapping[str, Any], command: str, results: str = OUT
) -> dict[str, Any]:
    """What `--write` records in the segmenter checkpoint (`write_operating_point`)."""
    return {
        **{f.name: chosen[f.name] for f in dataclasses.fields(Point)},
        "chosen_on": dict(chosen_on),
        "criterion": CRITERION,
        "ties": TIES,
        "command": command,
        "results": results,
        **{
            k: chosen[k]
            for k in ("success", "success_ci95", "spl", "spl_ci95", "stopped_at_wrong_object")
        },
    }


def sweep(
    points: Iterable[Point],
    setup: Setup,
    chosen_on: Mapping[str, Any],
    command: str,
    runner: Runner = xgx_eval,
    results: str = OUT,
    erosions: Sequence[int] = GOAL_ERODE_PX,
    verifies: Sequence[int] = VERIFY_STEPS,
    confirm: Setup | None = None,
    confirm_on: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Evaluate every point, then the best of them at each of `erosions` (`goal_erode_px`)
    that it does not have; then, if the best so far reads the goal evidence, it at each of
    `verifies` (`verify_steps`) and, if a nearer look wins, the evidence's stricter points again
    at that look and erosion (a look makes a stricter confirmation cheaper); choose one of all;
    with `confirm` (the confirmation's setup, `confirm_on` its episodes' facts), the points tied
    with it on success again on those episodes, the choice among them over both (`confirmed`):
    the content of `OUT`. `chosen_on`: the episodes' facts (`dataset_facts`); each evaluation
    must have run all of them."""
    points = list(points)
    rows = [evaluate_logged(point, setup, chosen_on, runner) for point in points]
    best = points[rows.index(choose(rows))]
    second = [
        dataclasses.replace(best, goal_erode_px=e) for e in erosions if e != best.goal_erode_px
    ]
    rows += [evaluate_logged(point, setup, chosen_on, runner) for point in second]
    ran = [*points, *second]
    best_eroded = ran[rows.index(choose(rows))]
    later: dict[str, Any] = {}
    if best_eroded.goal_evidence and verifies:
        third = [
            dataclasses.replace(best_eroded, verify_steps=v)
            for v in verifies
            if v != best_eroded.verify_steps
        ]
        rows += [evaluate_logged(point, setup, chosen_on, runner) for point in third]
        ran += third
        looked = ran[rows.index(choose(rows))]
        later["verify_steps"] = {"point": best_eroded.name, "verify_steps": list(verifies)}
        if looked.verify_steps != best_eroded.verify_steps:
            fourth = [p for p in stricter(evidence_grid(looked), looked) if p not in ran]
            rows += [evaluate_logged(point, setup, chosen_on, runner) for point in fourth]
            ran += fourth
            later["evidence_again"] = {
                "verify_steps": looked.verify_steps,
                "goal_erode_px": looked.goal_erode_px,
                "stricter_than": looked.name,
                "points": [p.name for p in fourth],
            }
    chosen = choose(rows)
    confirmation = None
    if confirm is not None:
        if confirm_on is None:
            raise ValueError("sweep: confirm needs confirm_on, its episodes' facts")
        confirmation = confirmed(ran, rows, confirm, confirm_on, runner)
        if confirmation is not None:
            chosen = confirmation["chosen_row"]
    point = operating_point(chosen, chosen_on, command, results)
    if confirmation is not None:
        point["confirmed_on"] = dict(confirmation["on"])
        point["episodes"] = chosen["episodes"]
    report = {
        "command": command,
        "criterion": CRITERION,
        "ties": TIES,
        "chosen_on": dict(chosen_on),
        "grid": {
            "with_goal_evidence": {
                "confirm_frames": list(CONFIRM_FRAMES),
                "confirm_probability": list(CONFIRM_PROBABILITIES),
            },
            "without_goal_evidence": {
                "threshold": list(THRESHOLDS),
                "min_component_pixels": list(MIN_COMPONENT_PIXELS),
            },
            "default": today().name,
            "then_at_the_best": {"point": best.name, "goal_erode_px": list(erosions)},
            **{f"then_{k}": v for k, v in later.items()},
        },
        "points": rows,
        "chosen": chosen["name"],
        "operating_point": point,
    }
    if confirmation is not None:
        report["confirmation"] = {k: v for k, v in confirmation.items() if k != "chosen_row"}
    return report


def finalists(ran: Sequence[Point], rows: Sequence[Mapping[str, Any]]) -> list[Point]:
    """The points of `ran` (their rows `rows`, in order) whose success equals the best's (the
    criterion's first key): what the confirmation decides between."""
    best = choose([dict(r) for r in rows])["success"]
    return [p for p, r in zip(ran, rows, strict=True) if r["success"] == best]


def confirmed(
    ran: Sequence[Point],
    rows: Sequence[Mapping[str, Any]],
    confirm: Setup,
    confirm_on: Mapping[str, Any],
    runner: Runner,
) -> dict[str, Any] | None:
    """The confirmation (module docstring): the `finalists` evaluated with `confirm`, each
    pooled with its first row (`pool`), the best of those by `CRITERION` (`chosen_row`); None
    when only one point has the best success."""
    tied = finalists(ran, rows)
    if len(tied) < 2:
        return None
    first = {r["name"]: r for r in rows}
    again = [evaluate_logged(p, confirm, confirm_on, runner) for p in tied]
    pooled = [pool(first[p.name], row) for p, row in zip(tied, again, strict=True)]
    return {
        "on": dict(confirm_on),
        "finalists": [p.name for p in tied],
        "points": again,
        "pooled": pooled,
        "chosen": choose(pooled)["name"],
        "chosen_row": choose(pooled),
    }


def pool(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    """One point's rows on two episode sets as one row over both: success and stops at a wrong
    object from the pooled counts (Wilson intervals), SPL the pooled mean with the normal
    interval of `xgx.task.metrics.mean_ci95` (each set's standard deviation recovered from its
    interval), failures summed."""
    from xgx.task import metrics

    if a["name"] != b["name"]:
        raise ValueError(f"pool: {a['name']} and {b['name']} are not the same point")
    n1, n2 = int(a["episodes"]), int(b["episodes"])
    n = n1 + n2
    wins = round(a["success"] * n1) + round(b["success"] * n2)
    success, s_lo, s_hi = metrics.wilson_ci95(wins, n)
    wrong = int(a["stopped_at_wrong_object"]) + int(b["stopped_at_wrong_object"])
    rate, w_lo, w_hi = metrics.wilson_ci95(wrong, n)
    m1, m2 = float(a["spl"]), float(b["spl"])
    mean = (n1 * m1 + n2 * m2) / n

    def var(row: Mapping[str, Any], count: int) -> float:  # sample variance, from the interval
        lo, hi = row["spl_ci95"]
        return (((hi - lo) / 2) * math.sqrt(count) / 1.96) ** 2

    squares = (n1 - 1) * var(a, n1) + n1 * m1**2 + (n2 - 1) * var(b, n2) + n2 * m2**2
    half = 1.96 * math.sqrt(max(0.0, squares - n * mean**2) / (n - 1)) / math.sqrt(n)
    failures = Counter(a.get("failures") or {})
    failures.update(b.get("failures") or {})
    return {
        "name": a["name"],
        **{f.name: a[f.name] for f in dataclasses.fields(Point)},
        "episodes": n,
        "success": success,
        "success_ci95": [s_lo, s_hi],
        "spl": mean,
        "spl_ci95": [mean - half, mean + half],
        "stopped_at_wrong_object": wrong,
        "stopped_at_wrong_object_rate": rate,
        "stopped_at_wrong_object_rate_ci95": [w_lo, w_hi],
        "failures": dict(failures),
        "out_dir": [a.get("out_dir"), b.get("out_dir")],
    }


def evaluate_logged(
    point: Point, setup: Setup, chosen_on: Mapping[str, Any], runner: Runner
) -> dict[str, Any]:
    """`evaluate_point`, checked to have run every episode of `chosen_on`, and logged."""
    t0 = time.perf_counter()
    row = evaluate_point(point, setup, runner)
    if row["episodes"] != chosen_on["episodes"]:
        raise RuntimeError(
            f"{point.name}: {row['episodes']} episodes evaluated, {chosen_on['episodes']} asked"
        )
    print(
        f"{point.name}: success {row['success']:.3f}, SPL {row['spl']:.3f}, "
        f"{row['stopped_at_wrong_object']} wrong-object stops ({time.perf_counter() - t0:.0f} s)",
        file=sys.stderr,
    )
    return row


def dataset_command(
    path: str = DATASET, first_house: int = FIRST_HOUSE, houses: int = HOUSES
) -> list[str]:
    """The `xgx dataset make` of the default episodes (`FIRST_HOUSE`, module docstring), or of
    the confirmation's (`CONFIRM_FIRST_HOUSE`, `CONFIRM_HOUSES`)."""
    return [
        XGX,
        "dataset",
        "make",
        "--split",
        "train",
        "--houses",
        str(houses),
        "--episodes-per-house",
        str(EPISODES_PER_HOUSE),
        "--first-house",
        str(first_house),
        "--out",
        path,
    ]


def house_range(frames: Mapping[str, Any]) -> range:
    """The house seeds of a segmenter's recorded `FrameConfig` (its `frames`, `val_frames`)."""
    from xgx.envs.objectnav.dataset import SPLIT_SEEDS

    first = frames.get("first_house")
    first = SPLIT_SEEDS[str(frames["split"])] if first is None else int(first)
    return range(first, first + int(frames["houses"]))


def held_out_problems(
    houses: set[int], segmenter_config: Mapping[str, Any], others: Mapping[str, set[int]]
) -> list[str]:
    """Why the episodes in `houses` may not choose the operating point: a house outside the
    train split, or one the segmenter's frames (its config) or another training file
    (`others`: name -> its houses) used. Empty: none."""
    from xgx.envs.objectnav.dataset import SPLIT_SEEDS

    problems = []
    outside = sorted(h for h in houses if not 0 <= h < SPLIT_SEEDS["val"])
    if outside:
        problems.append(
            f"houses {outside[:3]} are not training houses (0-{SPLIT_SEEDS['val'] - 1})"
        )
    for key in ("frames", "val_frames"):
        if isinstance(segmenter_config.get(key), Mapping):
            r = house_range(segmenter_config[key])
            if houses & set(r):
                problems.append(f"the segmenter's {key} came from houses {r.start}-{r.stop - 1}")
    for name, used in others.items():
        shared = sorted(houses & used)
        if shared:
            problems.append(f"{name} uses houses {shared[:3]}{' ...' if len(shared) > 3 else ''}")
    return problems


def houses_of(path: str) -> set[int]:
    from xgx.envs.objectnav import dataset as ds

    return {int(e.scene_seed) for e in ds.load(path)}


def dataset_facts(setup: Setup) -> dict[str, Any]:
    """The episodes the point is chosen on, for the record (`chosen_on`)."""
    from xgx.envs.objectnav import dataset as ds
    from xgx.utils.hashing import file_sha256

    episodes = ds.load(setup.dataset)
    n = len(episodes) if setup.episodes is None else min(setup.episodes, len(episodes))
    seeds = sorted({int(e.scene_seed) for e in episodes[:n]})
    return {
        "dataset": setup.dataset,
        "dataset_sha256": file_sha256(setup.dataset),
        "episodes": n,
        "houses": [seeds[0], seeds[-1]],
        "policy": setup.policy,
        "policy_sha256": file_sha256(setup.policy),
        "segmenter_sha256": file_sha256(setup.segmenter),
        "agent": "--agent policy exploit=true",
        "camera": setup.camera,
        "seed": setup.seed,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segmenter", default=SEGMENTER, help="segmenter checkpoint")
    parser.add_argument("--policy", default=POLICY, help="the explorer's checkpoint")
    parser.add_argument(
        "--dataset",
        default=DATASET,
        help="whole episodes of training houses (default made on first use)",
    )
    parser.add_argument("--episodes", type=int, default=None, help="the first N (default all)")
    parser.add_argument("--camera", default="128")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=1, help="xgx eval --jobs of each point")
    parser.add_argument("--runs", default=RUNS, help="each point's xgx eval folder goes here")
    parser.add_argument(
        "--confirm-dataset",
        default=CONFIRM_DATASET,
        help="the confirmation's whole episodes of other training houses (default made on "
        "first use)",
    )
    parser.add_argument(
        "--no-confirm", action="store_true", help="choose on --dataset alone (no confirmation)"
    )
    parser.add_argument("--out", default=OUT)
    parser.add_argument(
        "--write", action="store_true", help="record the chosen point in --segmenter"
    )
    args = parser.parse_args(argv)
    setup = Setup(
        args.segmenter, args.policy, args.dataset, args.episodes, args.camera, args.seed,
        args.jobs, args.runs,
    )  # fmt: skip
    confirm = None
    if not args.no_confirm:
        confirm = dataclasses.replace(
            setup, dataset=args.confirm_dataset, episodes=None, runs=f"{setup.runs}/confirm"
        )
    defaults = {
        DATASET: dataset_command(),
        CONFIRM_DATASET: dataset_command(CONFIRM_DATASET, CONFIRM_FIRST_HOUSE, CONFIRM_HOUSES),
    }
    for each in [setup, *([confirm] if confirm else [])]:
        if not Path(each.dataset).exists():
            if each.dataset not in defaults:
                raise SystemExit(f"{each.dataset} does not exist")
            subprocess.run(defaults[each.dataset], check=True)
    from xgx.perception.segmenter import load_checkpoint, write_operating_point

    others = {p: houses_of(p) for p in OTHER_TRAINING_DATA if Path(p).exists()}
    config = load_checkpoint(setup.segmenter)["config"]
    problems = held_out_problems(houses_of(setup.dataset), config, others)
    if confirm is not None:
        shared = houses_of(setup.dataset) & houses_of(confirm.dataset)
        problems += held_out_problems(houses_of(confirm.dataset), config, others)
        if shared:
            problems.append(f"{confirm.dataset} shares houses {sorted(shared)[:3]} with it")
    if problems:
        raise SystemExit(
            f"{setup.dataset} cannot choose the operating point: {'; '.join(problems)}"
        )
    command = shlex.join(
        ["python", "benchmarks/segmenter_operating_point.py", *(argv or sys.argv[1:])]
    )
    chosen_on = dataset_facts(setup)
    confirm_on = None if confirm is None else dataset_facts(confirm)
    report = sweep(
        grid(), setup, chosen_on, command, results=args.out, confirm=confirm, confirm_on=confirm_on
    )
    report["operating_point"]["date"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    report["written"] = bool(args.write)
    from xgx.utils.runs import write_json

    write_json(args.out, report)
    if args.write:
        write_operating_point(setup.segmenter, report["operating_point"])
    sys.stdout.write(json.dumps(report) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
