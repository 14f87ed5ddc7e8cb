"""`xgx demos`: record expert demonstrations on ObjectNav episodes, and load them for imitation.

A demonstration folder holds `meta.json` (expert, dataset and its sha256, camera, chunk size,
and the embodiment when it is not habitat: `demos_embodiment` reads it for `xgx il`) and
`chunk_{c:05d}.npz` files; chunk c holds the episodes [c*K, (c+1)*K) of the dataset (K =
`episodes_per_chunk`), written atomically, so an interrupted recording resumes by skipping the
chunks that exist (resuming is the default here: `meta.json` must match, so chunks of another
recording are never mixed in; `--overwrite` empties the folder), and `--jobs N` records chunks in
N processes, which die with this one. The folder is locked while a recording runs
(`xgx.utils.runs`); SIGINT/SIGTERM stop it between episodes with one line, keeping the whole
chunks written so far. Each chunk (numpy, compressed):

| array | dtype, shape | meaning |
|---|---|---|
| `rgb` | uint8 (S, H, W, 3) | the observation before each action (S steps in the chunk) |
| `depth_mm` | uint16 (S, H, W) | metric depth in millimetres, 0 where invalid |
| `gps` | float32 (S, 2) | metres (Habitat convention) |
| `compass` | float32 (S,) | radians |
| `action` | uint8 (S,) | the expert's action (Habitat ids) |
| `teacher` | bool (S,) | the action was the exploit module's (a composite expert in its exploit phase; absent in recordings made before it was added) |
| `episode_index`, `episode_len`, `objectgoal` | int32 (E,) | per episode, in order |
| `success`, `spl` | float32 (E,) | the expert's result |

`load_demos` concatenates episodes (by default the successful ones only) of one folder or of
several (same camera and embodiment, one after the other), optionally resizing the images to the
policy's resolution (area averaging, as the policy's encoder does) so that large demonstration
sets fit in memory; `load_demo_groups` reads a train / held-out split in one pass, without a
second copy of the whole set.
"""

from __future__ import annotations

import inspect
import json
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tyro

from xgx.envs.objectnav import dataset as ds
from xgx.exploit.module import resolve_exploit_rules
from xgx.task.embodiment import (
    DEFAULT_EMBODIMENT,
    HABITAT,
    Embodiment,
    embodiment_preset,
    recorded_embodiment,
)
from xgx.utils.config import RESUME_LATEST, require_positive
from xgx.utils.hashing import file_sha256
from xgx.utils.procs import Interrupted, StopFlag, child_init, stop_on_signals
from xgx.utils.runs import RunDir, write_json

META_VERSION = 1


@dataclass
class DemosConfig:
    """Record expert demonstrations (resumable, chunked, optionally in several processes)."""

    expert: str = "frontier"
    """frontier or shortest_path (any registered agent works)"""
    expert_option: list[str] = field(default_factory=list)
    """KEY=VALUE options of the expert, as `xgx eval --agent-option` (e.g. exploit_rules=range);
    the meta records them, and the exploit rules they resolve to"""
    split: str = "train"
    """dataset split (its default cached file is generated on first use)"""
    dataset: str | None = None
    """episode file (json.gz); overrides --split"""
    episodes: int | None = None
    """record the first N episodes of the file (default: all)"""
    camera: str = "128"
    """camera preset of the recorded frames"""
    embodiment: str = DEFAULT_EMBODIMENT
    """robot the expert drives (docs/embodiments.md): habitat, stretch, d435i or a YAML file;
    `xgx il` records it in its checkpoints"""
    out_dir: str = "runs/demos/frontier_train"
    """output folder; an existing one is resumed (its meta must match)"""
    overwrite: bool = False
    """empty an existing output folder and record from the start"""
    episodes_per_chunk: int = 16
    """episodes per chunk file (the unit of resumption)"""
    jobs: int = 1
    """worker processes"""
    seed: int = 0
    """environment seed"""
    progress: bool = True
    """progress bar on stderr"""


@dataclass
class Demos:
    """Demonstrations in memory, steps of all episodes concatenated."""

    rgb: np.ndarray
    """uint8 (S, h, w, 3)"""
    depth: np.ndarray
    """float16 (S, h, w, 1) metres"""
    gps: np.ndarray
    """float32 (S, 2)"""
    compass: np.ndarray
    """float32 (S, 1)"""
    objectgoal: np.ndarray
    """int64 (S, 1)"""
    action: np.ndarray
    """int64 (S,)"""
    episode_start: np.ndarray
    """int64 (E,) index of each episode's first step"""
    episode_len: np.ndarray
    """int64 (E,)"""
    episode_index: np.ndarray
    """int64 (E,) index in the dataset file"""
    teacher: np.ndarray | None = None
    """bool (S,): the expert's exploit module chose the action (None: not recorded)"""

    @property
    def num_steps(self) -> int:
        return int(self.action.shape[0])

    @property
    def num_episodes(self) -> int:
        return int(self.episode_len.shape[0])

    def subset(self, episodes: np.ndarray) -> Demos:
        """The demonstrations of the given episode positions (0..E-1), in that order."""
        pieces = [
            np.arange(self.episode_start[e], self.episode_start[e] + self.episode_len[e])
            for e in episodes
        ]
        steps = np.concatenate(pieces) if pieces else np.zeros(0, dtype=np.int64)
        lens = self.episode_len[episodes]
        starts = (np.cumsum(lens) - lens).astype(np.int64)
        return Demos(
            self.rgb[steps],
            self.depth[steps],
            self.gps[steps],
            self.compass[steps],
            self.objectgoal[steps],
            self.action[steps],
            starts,
            lens,
            self.episode_index[episodes],
            None if self.teacher is None else self.teacher[steps],
        )


def chunk_path(out_dir: Path, chunk: int) -> Path:
    return out_dir / f"chunk_{chunk:05d}.npz"


def expert_options(cfg: DemosConfig) -> dict[str, Any]:
    """The expert's `--expert-option`s, each typed by its factory (`xgx eval --agent-option`)."""
    from xgx.agents.registry import agent_options

    return agent_options(cfg.expert, cfg.expert_option)


def expert_rules(expert: str, options: dict[str, Any]) -> str | None:
    """The exploit rules `expert` runs with under `options`, resolved ('default' names a rule
    set that changes, `xgx.exploit.module.resolve_exploit_rules`); None: it has none."""
    from xgx.agents.registry import factory

    params = inspect.signature(factory(expert)).parameters
    if "exploit_rules" not in params:
        return None
    return resolve_exploit_rules(options.get("exploit_rules", params["exploit_rules"].default))


def meta_of(cfg: DemosConfig, dataset_path: str, n: int) -> dict[str, Any]:
    embodiment = embodiment_preset(cfg.embodiment)
    # habitat's folders keep the meta they always had (absent: habitat, `demos_embodiment`)
    extra: dict[str, Any] = {} if embodiment == HABITAT else {"embodiment": embodiment.to_dict()}
    options = expert_options(cfg)
    if options:  # absent: the expert's defaults, as in every folder made before the option
        extra["expert_options"] = options
    rules = expert_rules(cfg.expert, options)
    if rules is not None:
        extra["exploit_rules"] = rules
    return {
        "meta_version": META_VERSION,
        "expert": cfg.expert,
        "dataset": dataset_path,
        "dataset_sha256": file_sha256(dataset_path),
        "episodes": n,
        "camera": cfg.camera,
        "episodes_per_chunk": cfg.episodes_per_chunk,
        "seed": cfg.seed,
        **extra,
    }


def demos_embodiment(out_dir: str | os.PathLike[str]) -> Embodiment:
    """The embodiment a demonstration folder was recorded with (its `meta.json`; habitat when
    it names none, as every folder made before embodiments)."""
    meta_file = Path(out_dir) / "meta.json"
    meta = json.loads(meta_file.read_text()) if meta_file.exists() else {}
    return recorded_embodiment(meta, str(meta_file))


# immutable facts of a recording: a resumed run must agree on them (not the episode count:
# chunk c always holds the same episodes, so a recording can be extended or cut)
MATCH_KEYS = (
    "meta_version",
    "expert",
    "dataset_sha256",
    "camera",
    "episodes_per_chunk",
    "embodiment",
)


def check_meta(found: dict[str, Any], wanted: dict[str, Any], path: Path) -> None:
    """`SystemExit` naming the first immutable fact of the recording at `path` that this run
    would change: `MATCH_KEYS`, the expert's options (none in a folder made before them), and
    the exploit rules where the folder records them (it does since 'default' changed)."""
    keys = [*MATCH_KEYS, "expert_options"] + (["exploit_rules"] if "exploit_rules" in found else [])
    defaults: dict[str, Any] = {"expert_options": {}}
    for key in keys:
        if found.get(key, defaults.get(key)) != wanted.get(key, defaults.get(key)):
            raise SystemExit(
                f"{path}: recorded with {key}={found.get(key)!r}, this run asks for "
                f"{wanted.get(key)!r}; use another --out-dir"
            )


# ---------------------------------------------------------------------------------- recording

_WORKER: dict[str, Any] = {}


def _worker_env(cfg: DemosConfig, dataset_path: str) -> tuple[Any, Any]:
    if "env" not in _WORKER:
        from xgx.agents.registry import make_agent
        from xgx.envs.objectnav.env import ObjectNavEnv

        env = ObjectNavEnv(
            dataset_path=dataset_path,
            camera=cfg.camera,
            compute_coverage=False,
            embodiment=cfg.embodiment,
        )
        env.reset(seed=cfg.seed)
        _WORKER["env"] = env
        _WORKER["agent"] = make_agent(cfg.expert, env, **expert_options(cfg))
    return _WORKER["env"], _WORKER["agent"]


def record_episode(env: Any, agent: Any, index: int) -> dict[str, Any]:
    """Run the expert on episode `index`; the observations before each action and the actions."""
    obs, _ = env.reset(options={"episode_index": index})
    agent.reset()
    rgb, depth, gps, compass, actions, teacher = [], [], [], [], [], []
    while True:
        action = int(agent.act(obs))
        teacher.append(bool(getattr(agent, "teacher", False)))
        rgb.append(obs["rgb"])
        depth.append(np.round(np.asarray(obs["depth"])[..., 0] * 1000.0).astype(np.uint16))
        gps.append(obs["gps"])
        compass.append(float(np.asarray(obs["compass"]).reshape(-1)[0]))
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    metrics = info["metrics"]
    return {
        "rgb": np.stack(rgb),
        "depth_mm": np.stack(depth),
        "gps": np.asarray(gps, dtype=np.float32),
        "compass": np.asarray(compass, dtype=np.float32),
        "action": np.asarray(actions, dtype=np.uint8),
        "teacher": np.asarray(teacher, dtype=bool),
        "objectgoal": int(np.asarray(obs["objectgoal"]).reshape(-1)[0]),
        "success": float(metrics["success"]),
        "spl": float(metrics["spl"]),
    }


def write_chunk(path: Path, episodes: list[tuple[int, dict[str, Any]]]) -> None:
    """Write episodes [(dataset index, record)] as one compressed chunk, atomically."""
    arrays: dict[str, np.ndarray] = {
        key: np.concatenate([r[key] for _, r in episodes])
        for key in ("rgb", "depth_mm", "gps", "compass", "action", "teacher")
    }
    arrays["episode_index"] = np.asarray([i for i, _ in episodes], dtype=np.int32)
    arrays["episode_len"] = np.asarray([len(r["action"]) for _, r in episodes], dtype=np.int32)
    arrays["objectgoal"] = np.asarray([r["objectgoal"] for _, r in episodes], dtype=np.int32)
    arrays["success"] = np.asarray([r["success"] for _, r in episodes], dtype=np.float32)
    arrays["spl"] = np.asarray([r["spl"] for _, r in episodes], dtype=np.float32)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)  # type: ignore[arg-type]
    tmp.replace(path)


def _record_chunk(
    args: tuple[DemosConfig, str, int, int, str], stop: StopFlag | None = None
) -> dict[str, Any]:
    cfg, dataset_path, chunk, n, out_dir = args
    env, agent = _worker_env(cfg, dataset_path)
    k = cfg.episodes_per_chunk
    indices = range(chunk * k, min((chunk + 1) * k, n))
    t0 = time.perf_counter()
    episodes = []
    for i in indices:
        if stop:  # the chunk is not written: a resumed recording records it again
            raise Interrupted(stop.signum, None, f"chunk {chunk}")
        try:
            episodes.append((i, record_episode(env, agent, i)))
        except Exception as exc:  # name the episode; the chunk is not written, resume retries it
            raise RuntimeError(f"{cfg.expert} on episode {i} of {dataset_path}: {exc!r}") from exc
    write_chunk(chunk_path(Path(out_dir), chunk), episodes)
    return {
        "chunk": chunk,
        "episodes": len(episodes),
        "steps": sum(len(r["action"]) for _, r in episodes),
        "successes": sum(r["success"] for _, r in episodes),
        "seconds": time.perf_counter() - t0,
    }


def _init_worker(parent_pid: int | None = None) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ["LP_NUM_THREADS"] = "1"
    if parent_pid is not None:  # a worker process: die with the parent, leave Ctrl-C to it
        child_init(parent_pid)


def record(cfg: DemosConfig) -> dict[str, Any]:
    """Record (or resume) a demonstration folder; returns its summary (also `summary.json`)."""
    from xgx.agents.registry import factory

    factory(cfg.expert)  # fails early, naming the registered agents, for an unknown name
    radius = embodiment_preset(cfg.embodiment).agent_radius_m
    dataset_path = cfg.dataset or str(ds.default_split(cfg.split, agent_radius_m=radius))
    n_all = len(ds.load(dataset_path))
    n = n_all if cfg.episodes is None else min(cfg.episodes, n_all)
    require_positive(cfg, ("episodes_per_chunk", "jobs", "episodes"))
    resume = None if cfg.overwrite else RESUME_LATEST  # see the module docstring
    with RunDir.open(cfg.out_dir, resume, cfg.overwrite) as run, stop_on_signals() as stop:
        return _record(cfg, dataset_path, n, run.path, stop)


def _record(
    cfg: DemosConfig, dataset_path: str, n: int, out: Path, stop: StopFlag
) -> dict[str, Any]:
    meta = meta_of(cfg, dataset_path, n)
    meta_file = out / "meta.json"
    if meta_file.exists():
        check_meta(json.loads(meta_file.read_text()), meta, meta_file)
    write_json(meta_file, meta)
    k = cfg.episodes_per_chunk
    chunks = [c for c in range((n + k - 1) // k) if not chunk_path(out, c).exists()]
    todo = [(cfg, dataset_path, c, n, str(out)) for c in chunks]
    done_before = n - sum(min((c + 1) * k, n) - c * k for c in chunks)
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []

    def stopped() -> Interrupted:
        on_disk = len(list(out.glob("chunk_*[0-9].npz")))
        where = f"{on_disk} of {(n + k - 1) // k} chunks on disk in {out}"
        return Interrupted(stop.signum, None, where, "rerun the same command to resume")

    with _progress(cfg.progress, n, done_before, f"demos {cfg.expert}") as advance:
        if cfg.jobs <= 1:
            _init_worker()
            for args in todo:
                try:
                    results.append(_record_chunk(args, stop))
                except Interrupted:
                    raise stopped() from None
                advance(results[-1]["episodes"])
        else:
            ctx = mp.get_context("spawn")
            with ctx.Pool(cfg.jobs, initializer=_init_worker, initargs=(os.getpid(),)) as pool:
                it = pool.imap_unordered(_record_chunk, todo)
                while len(results) < len(todo):
                    if stop:
                        pool.terminate()  # half-recorded chunks are never written
                        raise stopped()
                    try:
                        result = it.next(timeout=0.5)
                    except mp.TimeoutError:
                        continue
                    results.append(result)
                    advance(result["episodes"])
    seconds = time.perf_counter() - t0
    summary = summarize(out)
    steps_now = sum(r["steps"] for r in results)
    summary.update(
        {
            "expert": cfg.expert,
            "camera": cfg.camera,
            "dataset": dataset_path,
            "this_run_seconds": seconds,
            "this_run_steps_per_s": steps_now / max(seconds, 1e-9),
            "jobs": cfg.jobs,
        }
    )
    write_json(out / "summary.json", summary)
    return summary


class _progress:
    """Context manager yielding `advance(n)`: a rich bar on stderr, or nothing."""

    def __init__(self, enabled: bool, total: int, done: int, label: str) -> None:
        self.enabled, self.total, self.done, self.label = enabled, total, done, label
        self._bar: Any = None

    def __enter__(self) -> Any:
        if not self.enabled:
            return lambda n: None
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._bar = Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=Console(stderr=True),
        )
        self._bar.__enter__()
        task = self._bar.add_task(self.label, total=self.total, completed=self.done)
        return lambda n: self._bar.advance(task, n)

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)


def summarize(out: Path) -> dict[str, Any]:
    """Counts over the chunks on disk: episodes, steps, expert success and SPL."""
    episodes = steps = 0
    success: list[float] = []
    spl: list[float] = []
    for path in sorted(out.glob("chunk_*[0-9].npz")):
        with np.load(path) as z:
            episodes += len(z["episode_len"])
            steps += int(z["episode_len"].sum())
            success += z["success"].tolist()
            spl += z["spl"].tolist()
    return {
        "episodes": episodes,
        "steps": steps,
        "expert_success": float(np.mean(success)) if success else float("nan"),
        "expert_spl": float(np.mean(spl)) if spl else float("nan"),
        "successful_episodes": int(sum(success)),
    }


# ------------------------------------------------------------------------------------ loading


def area_resize(images: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """(S, H, W, C) -> (S, h, w, C) float32 by averaging blocks; H, W multiples of h, w."""
    s, h0, w0, c = images.shape
    h, w = hw
    if (h0, w0) == (h, w):
        return images.astype(np.float32)
    if h0 % h or w0 % w:
        raise ValueError(f"cannot area-resize {h0}x{w0} to {h}x{w}: not an integer factor")
    fh, fw = h0 // h, w0 // w
    return images.reshape(s, h, fh, w, fw, c).astype(np.float32).mean(axis=(2, 4))


DemoFolders = str | os.PathLike[str] | Sequence[str | os.PathLike[str]]
"""One demonstration folder, or several read one after the other."""


def _folders(paths: DemoFolders) -> list[Path]:
    folders = [Path(paths)] if isinstance(paths, str | os.PathLike) else [Path(p) for p in paths]
    if not folders:
        raise ValueError("no demonstration folder given")
    return folders


def _chunk_files(paths: DemoFolders) -> list[Path]:
    """Every folder's chunks, folder after folder, each in chunk order; the folders must share a
    camera and an embodiment (their images and motion are mixed in one training set)."""
    folders = _folders(paths)
    metas = [_meta(f) for f in folders]
    for f, m in zip(folders[1:], metas[1:], strict=True):
        for key in ("camera", "embodiment"):
            if m.get(key) != metas[0].get(key):
                raise ValueError(
                    f"{f}: {key} {m.get(key)!r} differs from {folders[0]}'s "
                    f"{metas[0].get(key)!r}: demonstration folders trained on together must agree"
                )
    files = []
    for f in folders:
        found = sorted(f.glob("chunk_*[0-9].npz"))
        if not found:
            raise FileNotFoundError(f"no demonstration chunks in {f}")
        files += found
    return files


def _meta(folder: Path) -> dict[str, Any]:
    path = folder / "meta.json"
    return json.loads(path.read_text()) if path.exists() else {}


def _kept(z: Any, success_only: bool, room: int | None) -> np.ndarray:
    """bool (E,): the chunk's episodes that are loaded, given `room` episodes still allowed."""
    keep = z["success"] > 0.5 if success_only else np.ones(len(z["episode_len"]), dtype=bool)
    if room is not None:
        keep &= np.cumsum(keep) <= room
    return keep


def count_demos(
    paths: DemoFolders, success_only: bool = True, max_episodes: int | None = None
) -> int:
    """How many episodes `load_demos` returns (reads only the chunks' per-episode arrays)."""
    kept = 0
    for file in _chunk_files(paths):
        with np.load(file) as z:
            room = None if max_episodes is None else max_episodes - kept
            kept += int(_kept(z, success_only, room).sum())
        if max_episodes is not None and kept >= max_episodes:
            break
    return kept


def load_demos(
    paths: DemoFolders,
    image_hw: tuple[int, int] | None = None,
    success_only: bool = True,
    max_episodes: int | None = None,
) -> Demos:
    """Episodes of a demonstration folder (chunk order), or of several folders one after the
    other, images resized to `image_hw`."""
    return load_demo_groups(paths, [None], image_hw, success_only, max_episodes)[0]


def load_demo_groups(
    paths: DemoFolders,
    groups: Sequence[np.ndarray | None],
    image_hw: tuple[int, int] | None = None,
    success_only: bool = True,
    max_episodes: int | None = None,
) -> list[Demos]:
    """`load_demos(...).subset(group)` for each group of sorted episode positions (None: every
    episode), in one pass over the chunks and without holding the whole set besides the groups
    (a train / held-out split of a large set fits in memory once, not twice)."""
    parts = [_Parts() for _ in groups]
    kept = 0
    for file in _chunk_files(paths):
        with np.load(file) as z:
            keep = _kept(z, success_only, None if max_episodes is None else max_episodes - kept)
            positions = kept + np.arange(int(keep.sum()))
            kept += len(positions)
            for part, group in zip(parts, groups, strict=True):
                mine = keep.copy()
                if group is not None:
                    mine[keep] = np.isin(positions, group)
                if mine.any():
                    part.add(z, mine, image_hw)
        if max_episodes is not None and kept >= max_episodes:
            break
    for group in groups:
        if group is not None and len(group) and (group.min() < 0 or group.max() >= kept):
            raise IndexError(f"episode positions outside 0..{kept - 1}")
    full = [part.demos() for part in parts if part.lens]
    if not full:
        where = ", ".join(str(f) for f in _folders(paths))
        raise ValueError(f"{where}: no episodes left (success_only={success_only})")
    empty = full[0].subset(np.zeros(0, dtype=np.int64))  # a group of 0 episodes
    return [part.demos() if part.lens else empty for part in parts]


@dataclass
class _Parts:
    """The arrays of one group of episodes, chunk by chunk."""

    rgb: list[np.ndarray] = field(default_factory=list)
    depth: list[np.ndarray] = field(default_factory=list)
    gps: list[np.ndarray] = field(default_factory=list)
    compass: list[np.ndarray] = field(default_factory=list)
    goal: list[np.ndarray] = field(default_factory=list)
    action: list[np.ndarray] = field(default_factory=list)
    lens: list[np.ndarray] = field(default_factory=list)
    index: list[np.ndarray] = field(default_factory=list)
    teacher: list[np.ndarray] | None = field(default_factory=list)
    """None once a chunk without teacher flags is read"""

    def add(self, z: Any, keep: np.ndarray, image_hw: tuple[int, int] | None) -> None:
        lens = z["episode_len"].astype(np.int64)
        starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
        steps = np.concatenate(
            [np.arange(s, s + n) for s, n, k in zip(starts, lens, keep, strict=True) if k]
        )
        rgb, depth = z["rgb"][steps], z["depth_mm"][steps]
        if image_hw is not None:
            rgb = np.round(area_resize(rgb, image_hw)).astype(np.uint8)
            depth_m = area_resize(depth[..., None].astype(np.float32) / 1000.0, image_hw)
        else:
            depth_m = depth[..., None].astype(np.float32) / 1000.0
        self.rgb.append(rgb)
        self.depth.append(depth_m.astype(np.float16))
        self.gps.append(z["gps"][steps])
        self.compass.append(z["compass"][steps])
        self.goal.append(np.repeat(z["objectgoal"][keep], lens[keep]))
        self.action.append(z["action"][steps])
        if self.teacher is not None:
            self.teacher = self.teacher + [z["teacher"][steps]] if "teacher" in z.files else None
        self.lens.append(lens[keep])
        self.index.append(z["episode_index"][keep].astype(np.int64))

    def demos(self) -> Demos:
        lens = np.concatenate(self.lens)
        return Demos(
            rgb=np.concatenate(self.rgb),
            depth=np.concatenate(self.depth),
            gps=np.concatenate(self.gps).astype(np.float32),
            compass=np.concatenate(self.compass).astype(np.float32)[:, None],
            objectgoal=np.concatenate(self.goal).astype(np.int64)[:, None],
            action=np.concatenate(self.action).astype(np.int64),
            episode_start=(np.cumsum(lens) - lens).astype(np.int64),
            episode_len=lens,
            episode_index=np.concatenate(self.index),
            teacher=None if self.teacher is None else np.concatenate(self.teacher).astype(bool),
        )


def main(argv: list[str]) -> int:
    cfg = tyro.cli(DemosConfig, args=argv)
    try:
        summary = record(cfg)
    except Interrupted as exc:
        print(f"xgx demos: {exc}", file=sys.stderr)
        return exc.exit_code
    sys.stdout.write(json.dumps({**summary, "config": asdict(cfg)}) + "\n")
    return 0
