"""ObjectNav episode datasets: sampling, Habitat-style json.gz files, validation (the commands
`xgx dataset make` / `validate` are `xgx.envs.objectnav.dataset_cli`).

File layout (gzip-compressed JSON, close to Habitat's ObjectNav v1 format)::

    {"format": "xgx-objectnav-v1", "split": "val", "generator_version": 1, "config": {...},
     "category_to_task_category_id": {"chair": 0, ...},
     "episodes": [{"episode_id": "0", "scene_id": "house_1000000", "scene_seed": 1000000,
                   "start_position": [x, y, z], "start_rotation": [qx, qy, qz, qw],
                   "object_category": "bed",
                   "info": {"geodesic_distance": 4.2, "euclidean_distance": 3.1, "last_mile": false}}],
     "goals_by_category": {"house_1000000_bed": [{"object_id": 7, "object_category": "bed",
                           "position": [x, y, z], "view_points": [[x, y, z], ...]}]}}

Positions are metres in the house frame (x east, y north, z up, floor z = 0); the rotation is a
unit quaternion (x, y, z, w order, as Habitat) about +z: yaw = 2 atan2(qz, qw). View points in the
file are a subsample for inspection; the environment recomputes the exact set from the scene seed.

Sampling rules (DESIGN section 3): a category present in the scene, a navigable start whose
geodesic distance to the nearest view point is within [1, 30] m and whose geodesic / euclidean
ratio is at least 1.05. `--last-mile` instead samples starts 1.2-2.5 m from a goal instance,
facing it, with the goal visible (checked by rendering when a renderer is given), for the
exploit-module issues.

Starts and distances are those of an agent radius: the default agent's (habitat, 0.18 m) unless
`agent_radius_m` says otherwise (`xgx.task.embodiment`): `xgx dataset make --embodiment` records
the embodiment in `config.embodiment`, a cached default split of another radius records
`config.agent_radius_m` and carries the radius in its name (`default_path`).
"""

from __future__ import annotations

import gzip
import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.ndimage

from xgx.envs.objectnav.embodied_scene import load_scene_for
from xgx.envs.objectnav.house import GENERATOR_VERSION, scene_id
from xgx.envs.objectnav.scene import Scene, categories_in
from xgx.task.spec import AGENT_RADIUS_M, CATEGORIES, CATEGORY_ID

FORMAT = "xgx-objectnav-v1"
SPLIT_SEEDS: dict[str, int] = {"train": 0, "val": 1_000_000, "test": 2_000_000}
"""First house seed of each split; splits use disjoint seed ranges of 1e6 houses."""
DEFAULT_SIZES: dict[str, tuple[int, int]] = {"train": (100, 10), "val": (50, 4), "test": (50, 4)}
"""(houses, episodes per house) of the default cached splits."""
MAX_VIEW_POINTS_STORED = 16


class DatasetError(ValueError):
    """A malformed episode file; the message names the offending field."""


@dataclass(frozen=True)
class Episode:
    episode_id: str
    scene_id: str
    scene_seed: int
    start_position: tuple[float, float, float]
    start_rotation: tuple[float, float, float, float]
    object_category: str
    geodesic_distance: float
    euclidean_distance: float
    last_mile: bool = False

    @property
    def start_yaw_rad(self) -> float:
        return 2.0 * math.atan2(self.start_rotation[2], self.start_rotation[3])

    @property
    def category_id(self) -> int:
        return CATEGORY_ID[self.object_category]


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2))


@dataclass(frozen=True)
class SamplingRules:
    min_geodesic_m: float = 1.0
    """shortest start-to-goal geodesic distance"""
    max_geodesic_m: float = 30.0
    """longest start-to-goal geodesic distance"""
    min_geodesic_to_euclid: float = 1.05
    """reject starts with a (nearly) straight path to the goal"""
    last_mile: bool = False
    """sample starts 1.2-2.5 m from a goal instance, facing it (exploit-module episodes)"""
    last_mile_max_m: float = 2.5
    """last-mile starts lie within this euclidean distance of the goal object"""


# ----------------------------------------------------------------------------------------------
# sampling


def sample_episode(
    scene: Scene, category: str, rng: np.random.Generator, rules: SamplingRules
) -> Episode | None:
    """One episode of `category` in `scene` following `rules`, or None if no start qualifies."""
    grid = scene.grid
    goal = scene.goal_mask(category)
    geo = scene.goal_field(category)
    euclid = scipy.ndimage.distance_transform_edt(~goal) * grid.cell_size_m
    ok = (
        grid.navigable
        & (geo >= rules.min_geodesic_m)
        & (geo <= rules.max_geodesic_m)
        & (geo >= rules.min_geodesic_to_euclid * np.maximum(euclid, 1e-9))
    )
    cells = np.argwhere(ok)
    if len(cells) == 0:
        return None
    i, j = cells[int(rng.integers(len(cells)))]
    x, y = grid.cell_center(int(i), int(j))
    yaw = float(rng.uniform(-math.pi, math.pi))
    return _episode(scene, category, x, y, yaw, geo, float(euclid[i, j]), last_mile=False)


def _episode(
    scene: Scene,
    category: str,
    x: float,
    y: float,
    yaw: float,
    geo: np.ndarray,
    euclid_m: float,
    last_mile: bool,
) -> Episode:
    pos, rot = (x, y, 0.0), yaw_quaternion(yaw)
    geodesic = float(scene.grid.sample(geo, x, y))
    seed = scene.house.seed
    return Episode(
        "", scene.house.scene_id, seed, pos, rot, category, geodesic, euclid_m, last_mile
    )


def sample_last_mile_episode(
    scene: Scene,
    category: str,
    rng: np.random.Generator,
    rules: SamplingRules,
    renderer: Any = None,
    tries: int = 40,
) -> Episode | None:
    """A start 1.2 m to `rules.last_mile_max_m` from an instance of `category`, facing it.

    With a `HouseRenderer` (already showing this scene), the goal must also be visible: some
    pixels of the category with depth within `last_mile_max_m`. Without one, only the walls are
    checked for line of sight.
    """
    grid = scene.grid
    geo = scene.goal_field(category)
    objects = scene.house.objects_of(category)
    walls = scene.house.wall_rects()
    for _ in range(tries):
        obj = objects[int(rng.integers(len(objects)))]
        near = grid.cells_near(obj.footprint, rules.last_mile_max_m) & ~grid.cells_near(
            obj.footprint, 1.2
        )
        cells = np.argwhere(near & grid.navigable & (geo > 0.2) & np.isfinite(geo))
        if len(cells) == 0:
            continue
        i, j = cells[int(rng.integers(len(cells)))]
        x, y = grid.cell_center(int(i), int(j))
        ox, oy = obj.footprint.center
        yaw = math.atan2(oy - y, ox - x)
        if _segment_hits(walls, x, y, ox, oy):
            continue
        if renderer is not None:
            frame = renderer.render(x, y, yaw, renderer.camera.tilt_rad)
            goal_px = frame.semantic == CATEGORY_ID[category]
            depth = frame.depth_m[goal_px]
            if not np.any((depth > 0) & (depth <= rules.last_mile_max_m)):
                continue
        return _episode(
            scene, category, x, y, yaw, geo, obj.footprint.distance_to(x, y), last_mile=True
        )
    return None


def _segment_hits(rects: list[Any], x0: float, y0: float, x1: float, y1: float) -> bool:
    n = max(2, int(math.hypot(x1 - x0, y1 - y0) / 0.05))
    ts = np.linspace(0.0, 1.0, n)[1:-1]
    xs, ys = x0 + (x1 - x0) * ts, y0 + (y1 - y0) * ts
    return any(bool(np.any((xs > r.x0) & (xs < r.x1) & (ys > r.y0) & (ys < r.y1))) for r in rects)


def make_episodes(
    split: str,
    n_houses: int,
    episodes_per_house: int,
    rules: SamplingRules,
    seed: int = 0,
    first_house: int | None = None,
    renderer: Any = None,
    agent_radius_m: float = AGENT_RADIUS_M,
) -> tuple[list[Episode], dict[str, list[dict[str, Any]]]]:
    """Episodes and `goals_by_category` for houses `first_house + k` of `split`, for an agent
    of radius `agent_radius_m` (metres)."""
    first = SPLIT_SEEDS[split] if first_house is None else first_house
    rng = np.random.default_rng([seed, first])
    episodes: list[Episode] = []
    goals: dict[str, list[dict[str, Any]]] = {}
    for k in range(n_houses):
        scene = load_scene_for(first + k, agent_radius_m)
        cats = categories_in(scene)
        if renderer is not None:
            renderer.set_house(scene.house)
        made = 0
        for _ in range(episodes_per_house * 10):
            if made == episodes_per_house:
                break
            category = cats[int(rng.integers(len(cats)))]
            if rules.last_mile:
                ep = sample_last_mile_episode(scene, category, rng, rules, renderer)
            else:
                ep = sample_episode(scene, category, rng, rules)
            if ep is None:
                continue
            episodes.append(_with_id(ep, str(len(episodes))))
            key = goals_key(ep.scene_id, category)
            if key not in goals:
                goals[key] = goal_records(scene, category, rng)
            made += 1
    return episodes, goals


def check_in_scene(episode: Episode, scene: Scene) -> None:
    """Raise `DatasetError` unless `episode` can start in `scene`: its start is navigable (in
    the house, not inside a wall or furniture) and its category is present. The environment runs
    this at every reset; `check_starts` (`xgx dataset validate`, `xgx eval`) on every episode."""
    x, y, _ = episode.start_position
    where = f"episode {episode.episode_id}"
    if not scene.grid.is_navigable(x, y):
        raise DatasetError(
            f"{where}: start position ({x:.3f}, {y:.3f}) is not navigable in "
            f"{scene.house.scene_id} (inside an obstacle or outside the house)"
        )
    if not scene.house.objects_of(episode.object_category):
        raise DatasetError(
            f"{where}: no {episode.object_category} in {scene.house.scene_id} "
            f"(it has {', '.join(categories_in(scene))})"
        )


def check_starts(
    episodes: list[Episode],
    source: str | os.PathLike[str] = "<episodes>",
    agent_radius_m: float = AGENT_RADIUS_M,
) -> None:
    """`check_in_scene` for every episode in its scene for an agent of radius
    `agent_radius_m` (builds each house: ~30 ms a house); the `DatasetError` names `source`
    (the file) and the first bad episode by index and id."""
    for k, e in enumerate(episodes):
        try:
            check_in_scene(e, load_scene_for(e.scene_seed, agent_radius_m))
        except DatasetError as err:
            raise DatasetError(f"{source}: episodes[{k}]: {err}") from None


def _with_id(ep: Episode, episode_id: str) -> Episode:
    d = asdict(ep)
    d["episode_id"] = episode_id
    return Episode(**d)


def goals_key(scene: str, category: str) -> str:
    return f"{scene}_{category}"


def goal_records(scene: Scene, category: str, rng: np.random.Generator) -> list[dict[str, Any]]:
    out = []
    for obj in scene.house.objects_of(category):
        cells = np.argwhere(scene.view_points(obj))
        pick = cells[rng.permutation(len(cells))[:MAX_VIEW_POINTS_STORED]]
        view_points = [
            [*(round(v, 4) for v in scene.grid.cell_center(int(i), int(j))), 0.0] for i, j in pick
        ]
        out.append(
            {
                "object_id": obj.object_id,
                "object_name": obj.name,
                "object_category": category,
                "position": [round(v, 4) for v in obj.position],
                "view_points": view_points,
            }
        )
    return out


# ----------------------------------------------------------------------------------------------
# files


def to_json(
    episodes: list[Episode],
    goals: dict[str, list[dict[str, Any]]],
    split: str,
    config: dict[str, Any],
) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "split": split,
        "generator_version": GENERATOR_VERSION,
        "config": config,
        "category_to_task_category_id": dict(CATEGORY_ID),
        "episodes": [
            {
                "episode_id": e.episode_id,
                "scene_id": e.scene_id,
                "scene_seed": e.scene_seed,
                "start_position": [round(v, 5) for v in e.start_position],
                "start_rotation": [round(v, 7) for v in e.start_rotation],
                "object_category": e.object_category,
                "info": {
                    "geodesic_distance": round(e.geodesic_distance, 5),
                    "euclidean_distance": round(e.euclidean_distance, 5),
                    "last_mile": e.last_mile,
                },
            }
            for e in episodes
        ],
        "goals_by_category": goals,
    }


def save(path: str | os.PathLike[str], data: dict[str, Any]) -> None:
    """Write `data` to `path` atomically, byte for byte the same on every machine and run: the
    gzip header carries no file name and a zero time, so the sha256 that results record of an
    episode file identifies its episodes (a file remade on a fresh machine has the same hash)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + f".tmp{os.getpid()}")
    with (
        open(tmp, "wb") as raw,
        gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as gz,
    ):
        gz.write(json.dumps(data).encode("utf-8"))
    tmp.replace(path)


def _fail(where: str, msg: str) -> DatasetError:
    return DatasetError(f"{where}: {msg}")


def _number_list(value: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise _fail(where, f"expected a list of {n} numbers, got {value!r}")
    if not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value
    ):
        raise _fail(where, f"expected finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


def parse(data: Any) -> list[Episode]:
    """Validate a decoded dataset and return its episodes; `DatasetError` names the bad field."""
    if not isinstance(data, dict):
        raise _fail("<root>", "expected a JSON object")
    if data.get("format") != FORMAT:
        raise _fail("format", f"expected {FORMAT!r}, got {data.get('format')!r}")
    episodes = data.get("episodes")
    if not isinstance(episodes, list) or not episodes:
        raise _fail("episodes", "expected a non-empty list")
    goals = data.get("goals_by_category")
    if not isinstance(goals, dict):
        raise _fail("goals_by_category", "expected an object")
    out, seen = [], set()
    for k, e in enumerate(episodes):
        where = f"episodes[{k}]"
        if not isinstance(e, dict):
            raise _fail(where, "expected an object")
        for key in (
            "episode_id",
            "scene_id",
            "scene_seed",
            "start_position",
            "start_rotation",
            "object_category",
            "info",
        ):
            if key not in e:
                raise _fail(f"{where}.{key}", "missing")
        if not isinstance(e["episode_id"], str) or e["episode_id"] in seen:
            raise _fail(f"{where}.episode_id", f"expected a unique string, got {e['episode_id']!r}")
        seen.add(e["episode_id"])
        if (
            not isinstance(e["scene_seed"], int)
            or isinstance(e["scene_seed"], bool)
            or e["scene_seed"] < 0
        ):
            raise _fail(
                f"{where}.scene_seed", f"expected a non-negative integer, got {e['scene_seed']!r}"
            )
        if e["scene_id"] != scene_id(e["scene_seed"]):
            raise _fail(
                f"{where}.scene_id",
                f"expected {scene_id(e['scene_seed'])!r} for this scene_seed, got {e['scene_id']!r}",
            )
        pos = _number_list(e["start_position"], 3, f"{where}.start_position")
        rot = _number_list(e["start_rotation"], 4, f"{where}.start_rotation")
        if abs(math.hypot(*rot) - 1.0) > 1e-3 or abs(rot[0]) > 1e-6 or abs(rot[1]) > 1e-6:
            raise _fail(
                f"{where}.start_rotation",
                f"expected a unit quaternion about +z [0, 0, qz, qw], got {list(rot)}",
            )
        if e["object_category"] not in CATEGORY_ID:
            raise _fail(
                f"{where}.object_category",
                f"unknown category {e['object_category']!r}; expected one of {list(CATEGORIES)}",
            )
        info = e["info"]
        if not isinstance(info, dict) or "geodesic_distance" not in info:
            raise _fail(f"{where}.info.geodesic_distance", "missing")
        geo = info["geodesic_distance"]
        if not isinstance(geo, int | float) or not math.isfinite(geo) or geo < 0:
            raise _fail(
                f"{where}.info.geodesic_distance",
                f"expected a finite non-negative number, got {geo!r}",
            )
        if goals_key(e["scene_id"], e["object_category"]) not in goals:
            raise _fail(
                "goals_by_category",
                f"no entry {goals_key(e['scene_id'], e['object_category'])!r} for {where}",
            )
        out.append(
            Episode(
                e["episode_id"],
                e["scene_id"],
                e["scene_seed"],
                (pos[0], pos[1], pos[2]),
                (rot[0], rot[1], rot[2], rot[3]),
                e["object_category"],
                float(geo),
                float(info.get("euclidean_distance", 0.0)),
                bool(info.get("last_mile", False)),
            )
        )
    return out


def load(path: str | os.PathLike[str]) -> list[Episode]:
    """Episodes of a json.gz (or .json) file; raises `DatasetError` naming the malformed field."""
    path = Path(path)
    try:
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt", encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, json.JSONDecodeError, EOFError, UnicodeDecodeError) as err:
        raise DatasetError(f"{path}: cannot read a JSON dataset ({err})") from err
    try:
        return parse(data)
    except DatasetError as err:
        raise DatasetError(f"{path}: {err}") from None


def data_dir() -> Path:
    return Path(os.environ.get("XGX_DATA_DIR", "data")) / "objectnav"


def default_path(
    split: str, last_mile: bool = False, agent_radius_m: float = AGENT_RADIUS_M
) -> Path:
    """The cached default file of `split`; another agent radius than the default's adds it
    in millimetres (`val_r250mm_g6_50x4.json.gz`): its starts and distances are that radius's."""
    houses, per = DEFAULT_SIZES[split]
    tag = "_lastmile" if last_mile else ""
    if agent_radius_m != AGENT_RADIUS_M:
        tag += f"_r{agent_radius_m * 1000:g}mm"
    return data_dir() / f"{split}{tag}_g{GENERATOR_VERSION}_{houses}x{per}.json.gz"


def default_split(
    split: str, last_mile: bool = False, agent_radius_m: float = AGENT_RADIUS_M
) -> Path:
    """Path of the default cached dataset of `split` (for an agent of radius
    `agent_radius_m`), generating it on first use."""
    if split not in SPLIT_SEEDS:
        raise ValueError(f"unknown split {split!r}; expected one of {sorted(SPLIT_SEEDS)}")
    path = default_path(split, last_mile, agent_radius_m)
    if not path.exists():
        houses, per = DEFAULT_SIZES[split]
        rules = SamplingRules(last_mile=last_mile)
        episodes, goals = make_episodes(split, houses, per, rules, agent_radius_m=agent_radius_m)
        config: dict[str, Any] = {"houses": houses, "episodes_per_house": per, **asdict(rules)}
        if agent_radius_m != AGENT_RADIUS_M:  # the default agent's files stay as they were
            config["agent_radius_m"] = agent_radius_m
        save(path, to_json(episodes, goals, split, config))
    return path


# ----------------------------------------------------------------------------------------------
# CLI
