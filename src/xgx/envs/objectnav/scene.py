"""A navigable scene: a generated house, its navigation grid, goal view points and geodesic fields.

View points of an object are the navigable cells whose centre lies within `VIEW_POINT_RADIUS_M`
(1.0 m) of the object's footprint (DESIGN section 3) and whose straight line to the nearest point
of the footprint crosses no wall (a cell behind a wall is not a place to see the object from). Objects left without any view point (walled
in by other furniture) are removed from the house, so every remaining ObjectNav object is a
reachable goal; furniture that walls a doorway off is removed too, so every room stays reachable.
Distances in metres; axes as in `navigation`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from xgx.envs.objectnav.house import House, HouseObject, generate_house
from xgx.envs.objectnav.navigation import CELL_SIZE_M, NavGrid, build_nav_grid
from xgx.task.spec import AGENT_RADIUS_M, CATEGORIES

VIEW_POINT_RADIUS_M = 1.0


@dataclass
class Scene:
    house: House
    grid: NavGrid
    _fields: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def view_points(self, obj: HouseObject) -> np.ndarray:
        """bool (ny, nx): navigable cells within 1.0 m of `obj`, with no wall in between."""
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
        out = np.zeros(grid.shape, bool)
        out[ii[~blocked], jj[~blocked]] = True
        return out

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
        """float64 (ny, nx): geodesic distance (m) to the nearest view point of `category`."""
        if category not in CATEGORIES:
            raise ValueError(f"unknown object category {category!r}; expected one of {CATEGORIES}")
        if category not in self._fields:
            self._fields[category] = self.grid.geodesic_field(self.goal_mask(category))
        return self._fields[category]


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


@functools.lru_cache(maxsize=32)  # ~2 MB each (grid + geodesic fields)
def load_scene(seed: int) -> Scene:
    """The scene of house `seed` with the default agent (cached: scenes are immutable in use)."""
    return build_scene(generate_house(seed))


def categories_in(scene: Scene) -> list[str]:
    return [c for c in CATEGORIES if scene.house.objects_of(c)]
