"""`xgx eval`: run a registered agent on ObjectNav episodes; per-episode JSONL and a summary.

The loop is generic: an agent is any object with `reset()` and `act(obs) -> int`, built by
`xgx.agents.registry.make_agent(name, env, **options)` (privileged agents read the env). For each
episode it also rolls out the shortest-path oracle on the navigation grid alone (no rendering)
to get the oracle coverage behind SCov (paper Eq. 3). Outputs, under `--out-dir`:
`episodes.jsonl` (one record per episode) and `summary.json` (means with 95% confidence intervals,
the dataset with its sha256, the seed, the agent and its options). `--json` prints the summary.
"""

from __future__ import annotations

import inspect
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tyro

from xgx.agents.registry import Agent, factory, make_agent
from xgx.agents.shortest_path import oracle_poses
from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.eval import failures
from xgx.eval.trace import Tracer, episode_facts
from xgx.task import metrics
from xgx.utils.hashing import file_sha256

SUMMARY_KEYS = (
    "success",
    "spl",
    "soft_spl",
    "distance_to_goal",
    "coverage",
    "scov",
    "num_steps",
    "collisions",
)


@dataclass
class EvalConfig:
    """Evaluate an agent on ObjectNav; writes episodes.jsonl and summary.json."""

    agent: str = "shortest_path"
    """registered agent name (xgx.agents.registry.AGENTS)"""
    agent_option: list[str] = field(default_factory=list)
    """agent factory options as KEY=VALUE (values parsed as JSON when possible)"""
    split: str = "val"
    """dataset split (its default cached file is generated on first use)"""
    dataset: str | None = None
    """episode file (json.gz); overrides --split"""
    episodes: int | None = None
    """evaluate the first N episodes (default: all)"""
    camera: str = "paper"
    """camera preset: paper (640x480), 256, 128, or WxH"""
    seed: int = 0
    """seed of the environment (and of agents that take one)"""
    sliding: bool = False
    """slide along obstacles on collision"""
    out_dir: str | None = None
    """output folder (default: runs/eval/{agent}__{split}__{seed}__{time})"""
    json: bool = False
    """print the summary as JSON on stdout"""
    progress: bool = True
    """show a progress bar on stderr"""
    trace: bool = False
    """keep each episode's per-step trace in episodes.jsonl (poses, actions, phases, the
    explorer's action distribution), for `xgx objectnav replay`"""


UNIT_INTERVAL = ("spl", "soft_spl", "coverage", "scov")


def parse_options(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"agent option {item!r} is not KEY=VALUE")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def oracle_coverage(env: ObjectNavEnv) -> float:
    """%Cov of the shortest-path oracle on the env's current episode (grid only, no render)."""
    poses, _, _ = oracle_poses(
        env.grid, env.goal_field, env.start_pose, env.motion, env.success_distance_m, env.max_steps
    )
    return env.coverage_of(poses)


def run_episode(
    env: ObjectNavEnv, agent: Agent, index: int, keep_trace: bool = False
) -> dict[str, Any]:
    """One episode; returns the env's end-of-episode metrics, the agent's episode info, the
    trace facts (`xgx.eval.trace`), oracle coverage and SCov, and with `keep_trace` the
    per-step trace itself (`record["trace"]`, what the episode viewer replays)."""
    obs, _ = env.reset(options={"episode_index": index})
    agent.reset()
    tracer = Tracer()
    tracer.observe(env, obs)
    while True:
        action = agent.act(obs)
        tracer.acted(agent, action)
        obs, _, terminated, truncated, info = env.step(action)
        tracer.observe(env, obs)
        if terminated or truncated:
            break
    record = dict(info["metrics"])
    record["episode_index"] = index
    episode_info = getattr(agent, "episode_info", None)  # e.g. the composite agent's phases
    if episode_info is not None:
        record.update(episode_info())
    assert env.scene is not None and env.episode is not None
    record.update(episode_facts(tracer.trace, env.scene.house, env.episode.object_category))
    if keep_trace:
        record["trace"] = tracer.trace.to_json()
    record["oracle_coverage"] = oracle_coverage(env)
    record["scov"] = metrics.scov_term(
        bool(record["success"]), record["coverage"], record["oracle_coverage"]
    )
    return record


def evaluate(
    env: ObjectNavEnv,
    agent: Agent,
    indices: list[int],
    on_episode: Callable[[dict[str, Any]], object] | None = None,
    keep_trace: bool = False,
) -> list[dict[str, Any]]:
    records = []
    for i in indices:
        record = run_episode(env, agent, i, keep_trace)
        records.append(record)
        if on_episode is not None:
            on_episode(record)
    return records


def summarize(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Means and 95% CIs (Wilson for success, normal approximation otherwise, clipped to the
    metric's range)."""
    out: dict[str, Any] = {"episodes": len(records)}
    for key in SUMMARY_KEYS:
        values = [float(r[key]) for r in records if key in r]
        if not values:
            continue
        if key == "success":
            mean, lo, hi = metrics.wilson_ci95(int(sum(values)), len(values))
        else:
            mean, lo, hi = metrics.mean_ci95(values)
            lo = max(lo, 0.0)  # every metric here is non-negative; fractions are at most 1
            if key in UNIT_INTERVAL:
                hi = min(hi, 1.0)
        out[key] = mean
        out[f"{key}_ci95"] = [lo, hi]
    return out


def main(argv: list[str]) -> int:
    cfg = tyro.cli(EvalConfig, args=argv)
    dataset_path = cfg.dataset or str(ds.default_split(cfg.split))
    env = ObjectNavEnv(dataset_path=dataset_path, camera=cfg.camera, sliding=cfg.sliding)
    env.reset(seed=cfg.seed)
    options = parse_options(cfg.agent_option)
    if "seed" in inspect.signature(factory(cfg.agent)).parameters and "seed" not in options:
        options["seed"] = cfg.seed
    agent = make_agent(cfg.agent, env, **options)
    n = len(env.episodes) if cfg.episodes is None else min(cfg.episodes, len(env.episodes))
    stamp = time.strftime("%Y%m%d-%H%M%S")
    split = cfg.split if cfg.dataset is None else Path(cfg.dataset).name.split(".")[0]
    out_dir = Path(cfg.out_dir or f"runs/eval/{cfg.agent}__{split}__{cfg.seed}__{stamp}")
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with open(out_dir / "episodes.jsonl", "w") as jsonl:
        if cfg.progress:
            from rich.console import Console
            from rich.progress import Progress

            with Progress(console=Console(stderr=True), transient=True) as bar:
                task = bar.add_task(f"eval {cfg.agent}", total=n)

                def log(record: dict[str, Any]) -> None:
                    jsonl.write(json.dumps(record) + "\n")
                    bar.advance(task)

                records = evaluate(env, agent, list(range(n)), log, cfg.trace)
        else:
            records = evaluate(
                env, agent, list(range(n)), lambda r: jsonl.write(json.dumps(r) + "\n"), cfg.trace
            )
    seconds = time.perf_counter() - t0
    summary = summarize(records)
    summary["failures"] = failures.breakdown(records, env.max_steps)
    summary.update(
        {
            "agent": cfg.agent,
            "agent_options": options,
            "dataset": dataset_path,
            "dataset_sha256": file_sha256(dataset_path),
            "split": cfg.split if cfg.dataset is None else None,
            "seed": cfg.seed,
            "camera": cfg.camera,
            "sliding": cfg.sliding,
            "steps_per_s": sum(r["num_steps"] for r in records) / max(seconds, 1e-9),
            "seconds": seconds,
            "out_dir": str(out_dir),
            "command": "xgx eval " + " ".join(argv),
        }
    )
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    env.close()
    if cfg.json:
        sys.stdout.write(json.dumps(summary) + "\n")
    else:
        sys.stdout.write(
            f"{cfg.agent} on {dataset_path} (sha256 {summary['dataset_sha256'][:12]}, seed {cfg.seed}, "
            f"{len(records)} episodes)\n"
        )
        for key in SUMMARY_KEYS:
            if key in summary:
                lo, hi = summary[f"{key}_ci95"]
                sys.stdout.write(f"  {key:<17} {summary[key]:8.4f}  95% CI [{lo:.4f}, {hi:.4f}]\n")
        sys.stdout.write(f"  records: {out_dir}/episodes.jsonl, summary: {out_dir}/summary.json\n")
    return 0
