"""A navigable scene: a generated house, its navigation grid, goal view points and geodesic fields.

View points of an object are the navigable cells whose centre lies within `VIEW_POINT_RADIUS_M`
(1.0 m) of the object's footprint (DESIGN section 3) and whose straight line to the nearest point
of the footprint crosses no wall (a cell behind a wall is not a place to see the object from). Objects left without any view point (walled
in by other furniture) are removed from the house, so every remaining ObjectNav object is a
reachable goal; furniture that walls a doorway off is removed too, so every room stays reachable.
Distances in metres; axes as in `navigation`.

Scenes are immutable once built, so everything derived from one is computed once: the view
points of each object, the goal field of each category. `load_scene(seed)` returns a scene with
the goal field of every category present, keeps the last `SCENE_CACHE_SIZE` in memory and,
unless `XGX_SCENE_CACHE=0`, stores each on disk (`scene_store_dir`: under `data/`, ignored by
git): a house seen before, in this process or an earlier one, then costs a file read and the
house's regeneration instead of the grid, the view points and the fast marching (timings:
benchmarks/env_side.sh). The store's key names the generator version, a hash of the code that
builds scenes and the numerical libraries' versions, so an edit of that code never reads a stale
file (old folders can be deleted). A stored scene equals a built one exactly
(tests/objectnav/test_scene_cache.py).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xgx.envs.objectnav.house import GENERATOR_VERSION, House, HouseObject, generate_house
from xgx.envs.objectnav.navigation import CELL_SIZE_M, NavGrid, build_nav_grid
from xgx.task.spec import AGENT_RADIUS_M, CATEGORIES

VIEW_POINT_RADIUS_M = 1.0
SCENE_CACHE_SIZE = 128
"""scenes `load_scene` keeps in memory: the default train split's 100 houses fit. A scene holds
~2-3 MB once its goal fields are computed (float64 fields of ~40k cells, view points), so a
process that visits every train house holds ~250 MB; the any-angle graph (~6 MB) is dropped
once every category present has its field"""


@dataclass
class Scene:
    house: House
    grid: NavGrid
    _fields: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    _view_cells: dict[int, np.ndarray] = field(default_factory=dict, repr=False)
    """flat view point indices by object id (the house is not changed once the scene is built)"""

    def view_points(self, obj: HouseObject) -> np.ndarray:
        """bool (ny, nx): navigable cells within 1.0 m of `obj`, with no wall in between (a new
        array each call)."""
        out = np.zeros(self.grid.shape, bool)
        out.flat[self.view_cells(obj)] = True
        return out

    def view_cells(self, obj: HouseObject) -> np.ndarray:
        """int64 (K,): flat indices of the view points of `obj`, ascending; computed once per
        object of this scene (do not modify)."""
        objects = self.house.objects
        if not (obj.object_id < len(objects) and objects[obj.object_id] is obj):
            return self._compute_view_cells(obj)  # not one of this scene's objects
        if obj.object_id not in self._view_cells:
            self._view_cells[obj.object_id] = self._compute_view_cells(obj)
        return self._view_cells[obj.object_id]

    def _compute_view_cells(self, obj: HouseObject) -> np.ndarray:
        """int64 (K,): flat indices of the view points of `obj`, ascending."""
        grid = self.grid
        near = grid.cells_near(obj.footprint, VIEW_POINT_RADIUS_M) & grid.navigable
        ii, jj = np.nonzero(near)
        c = grid.cell_size_m
        px = grid.origin_xy[0] + (jj + 0.5) * c
        py = grid.origin_xy[1] + (ii + 0.5) * c
        f = obj.footprint
        qx, qy = np.clip(px, f.x0, f.x1), np.clip(py, f.y0, f.y1)  # nearest point of the object
        t = np.linspace(0.0, 1.0, int(np.ceil(VIEW_POINT_RADIUS_M / (0.4 * c))) + 1)[None, :]
        sx = ((px[:, None] + (qx - px)[:, None] * t - grid.origin_xy[0]) / c).astype(int)
        sy = ((py[:, None] + (qy - py)[:, None] * t - grid.origin_xy[1]) / c).astype(int)
        walls = self.wall_mask()
        blocked = walls[sy.clip(0, grid.shape[0] - 1), sx.clip(0, grid.shape[1] - 1)].any(axis=1)
        return np.asarray(np.ravel_multi_index((ii[~blocked], jj[~blocked]), grid.shape))

    def wall_mask(self) -> np.ndarray:
        """bool (ny, nx): cells whose centre lies inside a wall (or door frame) footprint."""
        if "walls" not in self._fields:
            mask = np.zeros(self.grid.shape, bool)
            for rect in self.house.wall_rects():
                mask |= self.grid.cells_near(rect, 1e-6)
            self._fields["walls"] = mask
        return self._fields["walls"]

    def goal_mask(self, category: str) -> np.ndarray:
        """bool (ny, nx): the view points of every instance of `category`."""
        objects = self.house.objects_of(category)
        if not objects:
            raise ValueError(f"category {category!r} is not present in {self.house.scene_id}")
        mask = np.zeros(self.grid.shape, bool)
        for obj in objects:
            mask |= self.view_points(obj)
        return mask

    def goal_field(self, category: str) -> np.ndarray:
        """float64 (ny, nx): geodesic distance (m) to the nearest view point of `category`
        (computed once per category; do not modify it)."""
        if category not in CATEGORIES:
            raise ValueError(f"unknown object category {category!r}; expected one of {CATEGORIES}")
        if category not in self._fields:
            self._fields[category] = self.grid.geodesic_field(self.goal_mask(category))
            if all(c in self._fields for c in self.house.categories_present()):
                self.grid.drop_graphs()  # no field left to compute: free the ~6 MB graph
        return self._fields[category]

    def goal_fields(self) -> dict[str, np.ndarray]:
        """The goal field of every category present (computed now where missing)."""
        return {c: self.goal_field(c) for c in self.house.categories_present()}


def build_scene(
    house: House, agent_radius_m: float = AGENT_RADIUS_M, cell_size_m: float = CELL_SIZE_M
) -> Scene:
    """Grid the house, keeping every doorway reachable and every ObjectNav object viewable.

    Furniture can wall off a doorway's clearance from the rest of its room; then the obstacle
    nearest that doorway is removed and the house gridded again. ObjectNav objects left without
    view points are removed the same way.
    """
    for _ in range(4 * len(house.objects) + 1):
        grid = build_nav_grid(house.obstacle_rects(), house.bounds, agent_radius_m, cell_size_m)
        scene = Scene(house, grid)
        cut_off = [d for d in house.doors if not grid.is_navigable(*d.center)]
        if cut_off:
            rooms = {r for d in cut_off for r in d.rooms}
            near = [o for o in house.objects if o.obstacle and o.room in rooms]
            if not near:
                raise RuntimeError(f"{house.scene_id}: doorways {cut_off} are not passable")
            gaps = [min(o.footprint.distance_to(*d.center) for d in cut_off) for o in near]
            _remove(house, [near[int(np.argmin(gaps))]])
            continue
        unviewable = [
            o for o in house.objects if o.category is not None and not scene.view_points(o).any()
        ]
        if not unviewable:
            return scene
        _remove(house, unviewable)
    raise RuntimeError(f"{house.scene_id}: could not make every doorway reachable")


def _remove(house: House, objects: list[HouseObject]) -> None:
    """Remove `objects` and whatever stands on them; renumber the rest."""
    drop = {id(o) for o in objects}
    for base in objects:
        for o in house.objects:
            if not o.obstacle and base.footprint.contains(o.footprint) and o.room == base.room:
                drop.add(id(o))
    house.objects = [o for o in house.objects if id(o) not in drop]
    for i, o in enumerate(house.objects):
        o.object_id = i


@functools.lru_cache(maxsize=SCENE_CACHE_SIZE)
def load_scene(seed: int) -> Scene:
    """The scene of house `seed` with the default agent and the goal field of every category
    present (cached in memory and on disk, see the module docstring: scenes are immutable in
    use)."""
    store = os.environ.get("XGX_SCENE_CACHE", "1") != "0"
    path = scene_store_dir() / f"house_{seed}.npz"
    scene = read_scene(path, seed) if store else None
    if scene is None:
        house = generate_house(seed)
        generated = list(house.objects)  # build_scene removes some and renumbers the others
        scene = build_scene(house)
        scene.goal_fields()  # all of them now: then the any-angle graph can go
        if store:
            write_scene(path, scene, generated)
    return scene


def categories_in(scene: Scene) -> list[str]:
    return [c for c in CATEGORIES if scene.house.objects_of(c)]


# ----------------------------------------------------------------------------------------------
# the disk store of built scenes


@functools.cache
def scene_store_key() -> str:
    """`g{generator version}_{hash}` of the code that builds a scene from a seed (the house
    package, this module, `navigation`, the task constants) and of numpy, scipy and scikit-fmm's
    versions: any change of them names a new folder."""
    here = Path(__file__).parent
    sources = sorted((here / "house").glob("*.py")) + [
        Path(__file__),
        here / "navigation.py",
        here.parents[1] / "task" / "spec.py",
    ]
    h = hashlib.sha256()
    for path in sources:
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    for dist in ("numpy", "scipy", "scikit-fmm"):
        h.update(f"{dist}={importlib.metadata.version(dist)}".encode())
    return f"g{GENERATOR_VERSION}_{h.hexdigest()[:12]}"


def scene_store_dir() -> Path:
    """Where `load_scene` stores scenes: `$XGX_DATA_DIR/objectnav/scenes/{scene_store_key}`."""
    return Path(os.environ.get("XGX_DATA_DIR", "data")) / "objectnav" / "scenes" / scene_store_key()


def write_scene(path: Path, scene: Scene, generated: list[HouseObject]) -> None:
    """Store `scene`, built from a house whose generator made the objects `generated`, with
    every goal field: which generated objects it kept, the navigable cells, the fields on them
    (inf elsewhere) and the view points of its ObjectNav objects. Written atomically."""
    index = {id(o): k for k, o in enumerate(generated)}
    kept = [index[id(o)] for o in scene.house.objects]
    nav = scene.grid.navigable
    arrays: dict[str, Any] = {"kept": np.asarray(kept, np.int64), "navigable": nav}
    for category, values in scene.goal_fields().items():
        if not np.isinf(values[~nav]).all():
            return  # not the layout this store assumes: keep it in memory only
        arrays[f"field_{category}"] = values[nav]
    goals = [o for o in scene.house.objects if o.category is not None]
    cells = [scene.view_cells(o) for o in goals]
    arrays["view_objects"] = np.asarray([o.object_id for o in goals], np.int64)
    arrays["view_counts"] = np.asarray([len(c) for c in cells], np.int64)
    arrays["view_cells"] = (
        np.concatenate(cells).astype(np.int64) if cells else np.zeros(0, np.int64)
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.stem}.tmp{os.getpid()}.npz")
    np.savez(tmp, **arrays)
    tmp.replace(path)


def read_scene(path: Path, seed: int) -> Scene | None:
    """The scene stored at `path` for house `seed`, or None when there is none (or it does not
    fit the regenerated house)."""
    try:
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
        return _stored_scene(arrays, seed)
    except (OSError, ValueError, EOFError, KeyError, IndexError, zipfile.BadZipFile):
        return None  # absent, cut short by a kill or written by other code: built again


def _stored_scene(arrays: dict[str, np.ndarray], seed: int) -> Scene | None:
    house = generate_house(seed)
    kept = arrays["kept"]
    if kept.size and int(kept.max()) >= len(house.objects):
        return None
    house.objects = [house.objects[int(k)] for k in kept]
    for i, o in enumerate(house.objects):
        o.object_id = i
    nav = arrays["navigable"]
    grid = NavGrid((house.bounds.x0, house.bounds.y0), CELL_SIZE_M, AGENT_RADIUS_M, nav)
    expected = (
        int(round(house.bounds.depth / CELL_SIZE_M)),
        int(round(house.bounds.width / CELL_SIZE_M)),
    )
    if grid.shape != expected:
        return None
    scene = Scene(house, grid)
    for category in house.categories_present():
        values = arrays.get(f"field_{category}")
        if values is None or values.shape != (int(nav.sum()),):
            return None
        full = np.full(nav.shape, np.inf)
        full[nav] = values
        scene._fields[category] = full
    counts = arrays["view_counts"]
    starts = np.cumsum(counts) - counts
    for object_id, start, count in zip(arrays["view_objects"], starts, counts, strict=True):
        scene._view_cells[int(object_id)] = arrays["view_cells"][start : start + count]
    return scene
