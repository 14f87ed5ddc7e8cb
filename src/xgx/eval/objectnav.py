"""`xgx eval`: run a registered agent on ObjectNav episodes; per-episode JSONL and a summary.

The loop is generic: an agent is any object with `reset()` and `act(obs) -> int`, built by
`xgx.agents.registry.make_agent(name, env, **options)` (privileged agents read the env). For each
episode it also rolls out the shortest-path oracle on the navigation grid alone (no rendering)
to get the oracle coverage behind SCov (paper Eq. 3). Outputs, under `--out-dir`:
`config.yaml` (what is evaluated), `episodes.jsonl` (one record per episode, appended and flushed
as each ends) and `summary.json` (written atomically: means with 95% confidence intervals, the
dataset with its sha256, the evaluated checkpoint's sha256, the exploit rules, the seed, the
agent and its options). The folder is `xgx.utils.runs`'s: an existing non-empty one is refused
unless `--resume` (keep its episodes, run the others) or `--overwrite`, and a lock keeps a second
evaluation out of it. `--json` prints the summary.

`--jobs N` splits the episodes to run into N contiguous blocks, each evaluated by a worker
process with its own environment, renderer and agent (one rasteriser and one torch thread each:
`LP_NUM_THREADS=1`, `OMP_NUM_THREADS=1`; workers die with the parent and leave Ctrl-C to it).
Records are appended as they arrive and `episodes.jsonl` is rewritten in episode order at the
end. An episode's record does not depend on the process that ran it, nor on the episodes run
before it: an agent that samples (`--agent policy`, `random`) has `seed_episode(index)`, called
before each episode, which gives episode k a random stream of its own (`xgx.utils.seeding`). So
per-episode records equal `--jobs 1`'s, and a `--resume`d run's equal an uninterrupted one's
(tests/objectnav/test_eval_jobs.py).
"""

from __future__ import annotations

import contextlib
import faulthandler
import inspect
import json
import multiprocessing as mp
import os
import queue
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tyro
import yaml

from xgx.agents.registry import Agent, agent_options, factory, make_agent
from xgx.agents.shortest_path import oracle_poses
from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.envs.objectnav.noise import NoiseConfig
from xgx.eval import failures
from xgx.eval.trace import Tracer, episode_facts
from xgx.exploit.module import legacy_rules_record, resolve_exploit_rules
from xgx.runtime.mcap_log import sim_episode_log
from xgx.task import metrics
from xgx.task.embodiment import DEFAULT_EMBODIMENT, embodiment_preset
from xgx.utils.checkpoint import fixed_on_resume
from xgx.utils.device import Device, resolve_device
from xgx.utils.hashing import file_sha256
from xgx.utils.options import option_types
from xgx.utils.procs import Interrupted, StopFlag, child_init, stop_on_signals
from xgx.utils.runlog import ProgressLine
from xgx.utils.runs import RunDir, append_line, read_jsonl, write_atomic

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
    """registered agent name (xgx.agents.registry.AGENTS), or module.path:factory for your own"""
    agent_option: list[str] = field(default_factory=list)
    """agent factory options as KEY=VALUE, typed by the factory (xgx.utils.options)"""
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
    noise: str = "none"
    """sensor and actuation noise (docs/noise.md): none, low, medium, high, or COMPONENT=LEVEL
    pairs such as depth=low,actuation=medium (components depth, rgb, actuation, odometry)"""
    embodiment: str = DEFAULT_EMBODIMENT
    """robot (docs/embodiments.md): habitat, stretch, d435i or a YAML file; --camera is then its
    camera's resolution; recorded in config and summary (a checkpoint of another one warns)"""
    out_dir: str | None = None
    """output folder (default: runs/eval/{agent}__{split}__{seed}__{time})"""
    json: bool = False
    """print the summary as JSON on stdout"""
    progress: bool = True
    """show a progress bar on stderr"""
    trace: bool = False
    """keep each episode's per-step trace in episodes.jsonl (poses, actions, phases, the
    explorer's action distribution), for `xgx objectnav replay`"""
    mcap: str | None = None
    """write each episode as an MCAP file into this folder (DIR/episode_0003.mcap: camera,
    depth, poses, exploit map, phase and action, for Foxglove; docs/runtime.md)"""
    resume: bool = False
    """continue an interrupted evaluation in --out-dir (its recorded episodes are kept)"""
    overwrite: bool = False
    """empty an existing --out-dir first (without this or --resume it is refused)"""
    jobs: int = 1
    """worker processes, each evaluating a contiguous block of the episodes (see the module
    docstring for agents that carry a random stream across episodes)"""
    device: Device = "auto"
    """where an agent's network runs (`--agent policy`): auto (cuda if torch sees a GPU), cpu
    or cuda; recorded in the agent options as the device it resolved to"""


UNIT_INTERVAL = ("spl", "soft_spl", "coverage", "scov")


def oracle_coverage(env: ObjectNavEnv) -> float:
    """%Cov of the shortest-path oracle on the env's current episode (grid only, no render)."""
    poses, _, _ = oracle_poses(
        env.grid, env.goal_field, env.start_pose, env.motion, env.success_distance_m, env.max_steps
    )
    return env.coverage_of(poses)


def run_episode(
    env: ObjectNavEnv,
    agent: Agent,
    index: int,
    keep_trace: bool = False,
    mcap_dir: str | None = None,
) -> dict[str, Any]:
    """One episode; returns the env's end-of-episode metrics, the agent's episode info, the
    trace facts (`xgx.eval.trace`), oracle coverage and SCov, and with `keep_trace` the
    per-step trace itself (`record["trace"]`, what the episode viewer replays). With
    `mcap_dir` every step also goes to the episode's MCAP file (`xgx.runtime.mcap_log`)."""
    obs, _ = env.reset(options={"episode_index": index})
    seed_episode = getattr(agent, "seed_episode", None)
    if seed_episode is not None:  # its own random stream: records do not depend on run order
        seed_episode(index)
    agent.reset()
    tracer = Tracer()
    tracer.observe(env, obs)
    mcap = None if mcap_dir is None else sim_episode_log(mcap_dir, env, index)
    while True:
        action = agent.act(obs)
        tracer.acted(agent, action)
        if mcap is not None:
            mcap.log_sim_step(env, agent, obs, action, index)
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
    if mcap is not None:
        mcap.close({k: record[k] for k in SUMMARY_KEYS})
    return record


def evaluate(
    env: ObjectNavEnv,
    agent: Agent,
    indices: list[int],
    on_episode: Callable[[dict[str, Any]], object] | None = None,
    keep_trace: bool = False,
    mcap_dir: str | None = None,
) -> list[dict[str, Any]]:
    records = []
    for i in indices:
        record = run_episode(env, agent, i, keep_trace, mcap_dir)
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


def make_env_and_agent(
    cfg: EvalConfig,
    options: dict[str, Any],
    dataset_path: str,
    episodes: list[ds.Episode] | None = None,
) -> tuple[ObjectNavEnv, Agent]:
    """The evaluation's environment (reset with the seed) and agent; a `--jobs` worker builds
    its own the same way."""
    env = ObjectNavEnv(
        dataset_path=dataset_path,
        episodes=episodes,
        camera=cfg.camera,
        sliding=cfg.sliding,
        noise=cfg.noise,
        embodiment=cfg.embodiment,
    )
    env.reset(seed=cfg.seed)
    return env, make_agent(cfg.agent, env, **options)


def main(argv: list[str]) -> int:
    cfg = tyro.cli(EvalConfig, args=argv)
    # bad input fails here, before any episode runs (xgx.cli prints it as one line)
    if cfg.episodes is not None and cfg.episodes <= 0:
        raise ValueError(f"--episodes must be positive, got {cfg.episodes}")
    if cfg.jobs <= 0:
        raise ValueError(f"--jobs must be positive, got {cfg.jobs}")
    NoiseConfig.parse(cfg.noise)  # a bad --noise fails before any episode
    radius = embodiment_preset(cfg.embodiment).agent_radius_m  # and a bad --embodiment
    options = agent_options(cfg.agent, cfg.agent_option)
    dataset_path = cfg.dataset or str(ds.default_split(cfg.split, agent_radius_m=radius))
    episodes = ds.load(dataset_path)
    if cfg.episodes is not None and cfg.episodes > len(episodes):
        # e.g. --split val is the 200-episode file; the tables' 400 are val_g6_100x4.json.gz
        raise ValueError(
            f"--episodes {cfg.episodes}: {dataset_path} holds {len(episodes)} episodes "
            "(another file with --dataset, or fewer episodes)"
        )
    ds.check_starts(episodes, dataset_path, radius)  # every start of the file, not only the first N
    if "seed" in inspect.signature(factory(cfg.agent)).parameters and "seed" not in options:
        options["seed"] = cfg.seed
    if "device" in inspect.signature(factory(cfg.agent)).parameters and "device" not in options:
        options["device"] = resolve_device(cfg.device).type
    env, agent = make_env_and_agent(cfg, options, dataset_path, episodes)
    n = len(env.episodes) if cfg.episodes is None else min(cfg.episodes, len(env.episodes))
    stamp = time.strftime("%Y%m%d-%H%M%S")
    split = cfg.split if cfg.dataset is None else Path(cfg.dataset).name.split(".")[0]
    agent_name = cfg.agent.replace(":", ".")  # a module.path:factory agent's folder name
    out_dir = Path(cfg.out_dir or f"runs/eval/{agent_name}__{split}__{cfg.seed}__{stamp}")
    with RunDir.open(out_dir, cfg.resume, cfg.overwrite) as run:
        try:
            summary = evaluate_into(run, cfg, argv, env, agent, options, dataset_path, n)
        except Interrupted as exc:
            print(f"xgx eval: {exc}", file=sys.stderr)
            return exc.exit_code
        finally:
            env.close()
    print_summary(cfg, summary)
    return 0


# settings an evaluation resumed with --resume may not change (compared by name with config.yaml)
FIXED_ON_RESUME = (
    "agent",
    "agent_options",
    "dataset_sha256",
    "checkpoint_sha256",
    "segmenter_sha256",
    "exploit_rules",
    "seed",
    "camera",
    "sliding",
    "noise",
    "embodiment",
    "trace",
)


def run_facts(cfg: EvalConfig, options: dict[str, Any], dataset_path: str) -> dict[str, Any]:
    """What identifies an evaluation: the agent, its options and the hashes of its checkpoint and
    learned segmenter (`segmenter=PATH.pt`; None without one or for a `module:factory`), the
    dataset and its hash, the exploit rules (None for an agent without them), seed, camera."""
    build = factory(cfg.agent)
    params = inspect.signature(build).parameters
    rules = options.get("exploit_rules")
    if rules is None and "exploit_rules" in params:
        rules = params["exploit_rules"].default
    elif rules is None and "exploit_rules" in option_types(build):
        rules = "default"  # declared among **options (`exploit_lastmile`): the module's default
    if rules is not None:  # the rule set run, not 'default' (what it names changes)
        rules = resolve_exploit_rules(rules)
    checkpoint = options.get("checkpoint")
    segmenter = options.get("segmenter")
    learned = isinstance(segmenter, str | Path) and str(segmenter).endswith(".pt")
    segmenter_sha = file_sha256(segmenter) if learned and segmenter is not None else None
    return {
        "agent": cfg.agent,
        "agent_options": options,
        "checkpoint_sha256": file_sha256(checkpoint) if checkpoint else None,
        # the segmenter's weights and recorded operating point (a re-export keeps its path)
        "segmenter_sha256": segmenter_sha,
        "exploit_rules": rules,
        "dataset": dataset_path,
        "dataset_sha256": file_sha256(dataset_path),
        "split": cfg.split if cfg.dataset is None else None,
        "seed": cfg.seed,
        "camera": cfg.camera,
        "sliding": cfg.sliding,
        "noise": str(NoiseConfig.parse(cfg.noise)),
        "embodiment": embodiment_preset(cfg.embodiment).to_dict(),
        "trace": cfg.trace,
    }


def evaluate_into(
    run: RunDir,
    cfg: EvalConfig,
    argv: list[str],
    env: ObjectNavEnv,
    agent: Agent,
    options: dict[str, Any],
    dataset_path: str,
    n: int,
) -> dict[str, Any]:
    """Run the first `n` episodes into the folder: `config.yaml` (what is evaluated),
    `episodes.jsonl` (one record appended and flushed per episode) and `summary.json` (written
    atomically at the end). With `--resume` the episodes already recorded are kept (a line cut
    short by a kill is dropped) and the others run, each from its own random stream, as in an
    uninterrupted run. SIGINT/SIGTERM stop after the current episode."""
    facts = run_facts(cfg, options, dataset_path)
    # who may call STOP (`xgx.policy.stop`; None: an agent without the choice, e.g. frontier)
    facts["stop_owner"] = getattr(agent, "stop_owner", None)
    # when the exploit module takes over (`xgx.exploit.handover`; None: an agent without one)
    facts["handover"] = getattr(agent, "handover", None)
    # its switch distance (metres) and where it came from (option, checkpoint or preset)
    facts["handover_distance"] = getattr(agent, "handover_distance", None)
    # the learned segmenter's operating point as run (`xgx.perception.segmenter`; None: none)
    facts["operating_point"] = getattr(agent, "operating_point", None)
    # how a learned segmenter's network ran (`xgx.perception.segmenter.RUNTIMES`; None: none)
    facts["segmenter_runtime"] = getattr(getattr(agent, "segmenter", None), "runtime", None)
    # how a trained policy's step ran (`xgx.policy.runtime.POLICY_RUNTIMES`; None: no policy)
    explorer = getattr(agent, "explorer", agent)
    facts["policy_runtime"] = getattr(getattr(explorer, "step", None), "runtime", None)
    jsonl_path = run.path / "episodes.jsonl"
    done: list[dict[str, Any]] = []
    if run.resume is not None and (run.path / "config.yaml").exists():
        saved = legacy_rules_record(yaml.safe_load((run.path / "config.yaml").read_text()) or {})
        fixed_on_resume(saved, facts, FIXED_ON_RESUME, str(run.path / "config.yaml"))
        done = [r for r in read_jsonl(jsonl_path) if r.get("episode_index", n) < n]
    run.write_config(facts)
    write_atomic(jsonl_path, "".join(json.dumps(r) + "\n" for r in done))
    todo = sorted(set(range(n)) - {int(r["episode_index"]) for r in done})
    new_steps = 0
    t0 = time.perf_counter()
    with (
        open(jsonl_path, "a") as jsonl,
        stop_on_signals() as stop,
        ProgressLine(f"eval {cfg.agent}", n, len(done), "episodes", cfg.progress) as bar,
    ):

        def interrupted() -> Interrupted:
            return Interrupted(stop.signum, None, f"{len(done)} of {n} episodes in {jsonl_path}")

        def log(record: dict[str, Any]) -> None:
            nonlocal new_steps
            append_line(jsonl, json.dumps(record))
            done.append(record)
            new_steps += int(record["num_steps"])
            bar.update(len(done))
            if stop:
                raise interrupted()

        if cfg.jobs <= 1:
            evaluate(env, agent, todo, log, cfg.trace, cfg.mcap)
        else:
            evaluate_in_workers(cfg, options, dataset_path, todo, log, stop, interrupted)
    seconds = time.perf_counter() - t0
    previous = run.path / "summary.json"
    if not todo and previous.exists():  # a finished evaluation resumed: its summary as it was
        return dict(json.loads(previous.read_text()))  # (not this no-op's 0 s and 0 steps/s)
    records = sorted(done, key=lambda r: int(r["episode_index"]))
    if cfg.jobs > 1:  # appended as the workers finished them: in episode order now
        write_atomic(jsonl_path, "".join(json.dumps(r) + "\n" for r in records))
    summary = summarize(records)
    summary["failures"] = failures.breakdown(records, env.max_steps)
    summary.update(facts)
    summary.update(
        {
            "steps_per_s": new_steps / max(seconds, 1e-9),
            "seconds": seconds,
            "resumed_episodes": n - len(todo),
            "jobs": cfg.jobs,
            "out_dir": str(run.path),
            "command": "xgx eval " + " ".join(argv),
        }
    )
    run.write_json("summary.json", summary)
    return summary


def blocks(indices: list[int], jobs: int) -> list[list[int]]:
    """`indices` in at most `jobs` contiguous blocks of nearly equal size (none empty)."""
    k, extra = divmod(len(indices), jobs)
    out, start = [], 0
    for j in range(jobs):
        size = k + (1 if j < extra else 0)
        if size:
            out.append(indices[start : start + size])
        start += size
    return out


@contextlib.contextmanager
def _environ(**values: str) -> Iterator[None]:
    """Set environment variables for the processes started inside (spawned children copy the
    parent's environment at start); restored afterwards."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _worker(
    cfg: EvalConfig,
    options: dict[str, Any],
    dataset_path: str,
    indices: list[int],
    results: Any,
    parent_pid: int,
    fault_path: str,
) -> None:
    """A `--jobs` worker: evaluate `indices` in order, putting ('record', record) on `results`
    for each, then ('done', None); ('error', text) if anything fails. A fatal signal (a
    segfault in native code) writes the Python stack of every thread to `fault_path`
    (`faulthandler`), which the parent reports."""
    child_init(parent_pid)
    index = None
    with open(fault_path, "w") as fault:
        faulthandler.enable(fault, all_threads=True)
        try:
            env, agent = make_env_and_agent(cfg, options, dataset_path)
            for index in indices:
                results.put(("record", run_episode(env, agent, index, cfg.trace, cfg.mcap)))
            env.close()
            results.put(("done", None))
        except BaseException as exc:  # reported to the parent, which stops the others
            where = "building the env and agent" if index is None else f"episode {index}"
            results.put(("error", f"{where}: {exc!r}\n{traceback.format_exc()}"))
        finally:
            faulthandler.disable()


def worker_death(name: str, exitcode: int, block: list[int], done: set[int], fault: str) -> str:
    """The message for a worker that died: its exit code (the signal's name for a negative
    one), the episode it was running (the first of its `block` without a record in `done`), the
    Python stack `faulthandler` wrote at the fault (`fault`, the file's text), and that the
    records so far are kept for `--resume`."""
    how = f"exit code {exitcode}"
    if exitcode < 0:
        with contextlib.suppress(ValueError):
            how += f", {signal.Signals(-exitcode).name}"
    running = next((i for i in block if i not in done), None)
    where = "" if running is None else f" in episode {running}"
    stack = fault.strip()
    stack = f"; its Python stack at the fault:\n{stack}\n" if stack else "; "
    return (
        f"xgx eval: worker {name} died ({how}){where}{stack}"
        "the records before it are kept: --resume evaluates the rest"
    )


def evaluate_in_workers(
    cfg: EvalConfig,
    options: dict[str, Any],
    dataset_path: str,
    indices: list[int],
    on_episode: Callable[[dict[str, Any]], object],
    stop: StopFlag,
    interrupted: Callable[[], Exception],
) -> None:
    """`evaluate` over `cfg.jobs` worker processes (contiguous blocks of `indices`): calls
    `on_episode` with each record as it arrives. A stop request (`stop`: raises
    `interrupted()`), a worker's error or its death stops every worker; they are gone when this
    returns or raises."""
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    faults = tempfile.TemporaryDirectory(prefix="xgx-eval-faults-")
    worker_blocks = blocks(indices, cfg.jobs)
    fault_paths = [
        os.path.join(faults.name, f"xgx-eval-{k}.txt") for k in range(len(worker_blocks))
    ]
    workers = [
        ctx.Process(
            target=_worker,
            args=(cfg, options, dataset_path, block, results, os.getpid(), fault_paths[k]),
            name=f"xgx-eval-{k}",
            daemon=True,
        )
        for k, block in enumerate(worker_blocks)
    ]
    done: set[int] = set()
    try:
        # one rasteriser thread and one torch thread per worker: the cores are the workers'
        with _environ(LP_NUM_THREADS="1", OMP_NUM_THREADS="1"):
            for w in workers:
                w.start()
        finished = 0
        while finished < len(workers):
            if stop:
                raise interrupted()
            try:
                kind, payload = results.get(timeout=0.5)
            except queue.Empty:
                dead = [k for k, w in enumerate(workers) if w.exitcode not in (None, 0)]
                if dead:
                    k = dead[0]
                    fault = Path(fault_paths[k]).read_text(errors="replace")
                    code = workers[k].exitcode
                    assert code is not None
                    raise RuntimeError(
                        worker_death(workers[k].name, code, worker_blocks[k], done, fault)
                    ) from None
                continue
            if kind == "record":
                done.add(int(payload["episode_index"]))
                on_episode(payload)
            elif kind == "done":
                finished += 1
            else:
                raise RuntimeError(f"xgx eval: a worker failed at {payload}")
    finally:
        for w in workers:
            if w.is_alive():
                w.terminate()
        for w in workers:
            w.join(timeout=10)
        results.close()
        faults.cleanup()


def print_summary(cfg: EvalConfig, summary: dict[str, Any]) -> None:
    if cfg.json:
        sys.stdout.write(json.dumps(summary) + "\n")
        return
    out_dir = summary["out_dir"]
    sys.stdout.write(
        f"{cfg.agent} on {summary['dataset']} (sha256 {summary['dataset_sha256'][:12]}, "
        f"seed {cfg.seed}, {summary['episodes']} episodes)\n"
    )
    for key in SUMMARY_KEYS:
        if key in summary:
            lo, hi = summary[f"{key}_ci95"]
            sys.stdout.write(f"  {key:<17} {summary[key]:8.4f}  95% CI [{lo:.4f}, {hi:.4f}]\n")
    sys.stdout.write(f"  records: {out_dir}/episodes.jsonl, summary: {out_dir}/summary.json\n")
