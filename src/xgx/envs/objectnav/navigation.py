"""Navigation grid, geodesic distances (fast marching) and the agent's kinematics.

Grid convention: row i is y, column j is x; cell (i, j) covers
[x0 + j c, x0 + (j + 1) c] x [y0 + i c, y0 + (i + 1) c] with c = `cell_size_m`, and its centre is
at (x0 + (j + 0.5) c, y0 + (i + 0.5) c). World frame x east, y north (metres); yaw counter-clockwise
from +x (radians). A cell is navigable when the exact distance from its centre to every obstacle
footprint (axis-aligned rectangles: walls and furniture) exceeds the agent radius, survives a
morphological opening of radius 0.1 m (necks narrower than ~0.2 m are closed), and lies in the
largest 4-connected free component (islands behind furniture are not navigable).

Geodesic distances come from `skfmm.distance` on the navigable cells (second order). The zero
level set of the marching front lies half a cell outside the target cells, so half a cell is
added back: the field is the distance to the nearest target cell centre, 0 on targets, inf where
unreachable. Marching over-estimates paths that bend round corners (up to 3% through a door,
docs/metrics.md), so the field is the minimum with an any-angle Dijkstra over straight free
segments between cell centres (48 directions, within 0.75% of the straight-segment optimum).
Continuous positions are read by bilinear interpolation of the cell centres.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.ndimage
import scipy.sparse
import scipy.sparse.csgraph
import skfmm

from xgx.envs.objectnav.house import Rect
from xgx.task.spec import (
    ACTION_NAMES,
    AGENT_RADIUS_M,
    LOOK_DOWN,
    LOOK_UP,
    MOVE_FORWARD,
    STOP,
    TURN_LEFT,
    TURN_RIGHT,
    Motion,
    wrap_angle,
)

CELL_SIZE_M = 0.05
NECK_RADIUS_M = 0.1
ANY_ANGLE_OFFSET = 4


@dataclass
class NavGrid:
    """Navigable cells of a house (see the module docstring for the axes)."""

    origin_xy: tuple[float, float]
    cell_size_m: float
    agent_radius_m: float
    navigable: np.ndarray  # bool (ny, nx)
    _graphs: dict[tuple[int, int], scipy.sparse.csr_matrix] = dataclasses.field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    """any-angle graphs by (max_offset, id of `navigable`), see `any_angle_field`"""

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.navigable.shape[0]), int(self.navigable.shape[1]))

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        c = self.cell_size_m
        return (
            int(math.floor((y_m - self.origin_xy[1]) / c)),
            int(math.floor((x_m - self.origin_xy[0]) / c)),
        )

    def cell_center(self, i: int, j: int) -> tuple[float, float]:
        c = self.cell_size_m
        return (self.origin_xy[0] + (j + 0.5) * c, self.origin_xy[1] + (i + 0.5) * c)

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """x (nx,) and y (ny,) of the cell centres."""
        c = self.cell_size_m
        ny, nx = self.shape
        return (
            self.origin_xy[0] + (np.arange(nx) + 0.5) * c,
            self.origin_xy[1] + (np.arange(ny) + 0.5) * c,
        )

    def is_navigable(self, x_m: float, y_m: float) -> bool:
        i, j = self.cell_of(x_m, y_m)
        ny, nx = self.shape
        return 0 <= i < ny and 0 <= j < nx and bool(self.navigable[i, j])

    def segment_free(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        """True when every point of the segment (sampled every half cell) is navigable."""
        n = max(1, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / (0.5 * self.cell_size_m))))
        return all(
            self.is_navigable(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n) for k in range(n + 1)
        )

    def cells_near(self, rect: Rect, distance_m: float) -> np.ndarray:
        """bool (ny, nx): cells whose centre lies within `distance_m` of `rect`."""
        return _within(self, rect, distance_m)

    def geodesic_field(self, targets: np.ndarray, refine: bool = True) -> np.ndarray:
        """float64 (ny, nx): geodesic distance (m) to the nearest target cell; inf if unreachable.

        Fast marching, then (`refine`) the minimum with an any-angle shortest path on the cells
        (`any_angle_field`): marching over-estimates paths that bend round obstacle corners.
        """
        targets = targets & self.navigable
        if not targets.any():
            raise ValueError("geodesic_field: no navigable target cell")
        phi = np.where(targets, -1.0, 1.0)
        dist = skfmm.distance(
            np.ma.MaskedArray(phi, mask=~self.navigable), dx=self.cell_size_m, order=2
        )
        field = np.ma.filled(dist.astype(np.float64), np.inf) + 0.5 * self.cell_size_m
        field[targets] = 0.0
        field[~self.navigable] = np.inf
        if refine:
            field = np.minimum(field, self.any_angle_field(targets))
        return np.asarray(field)

    def any_angle_field(
        self, targets: np.ndarray, max_offset: int = ANY_ANGLE_OFFSET
    ) -> np.ndarray:
        """Shortest paths between cell centres along straight free segments (Dijkstra).

        Edges join each navigable cell to the cells at offsets (di, dj), |di|, |dj| <= max_offset,
        whose segment is navigable at every half cell (the same test as a forward move): 48
        directions for max_offset 4, so a path is at most 1 / cos(7 deg) - 1 = 0.75% too long.
        The graph depends on the grid only, so it is built once per grid (a new goal category in
        the same house, as at most episode resets, then costs only the Dijkstra).
        """
        ny, nx = self.navigable.shape
        index = np.arange(ny * nx).reshape(ny, nx)
        dist = scipy.sparse.csgraph.dijkstra(
            self._any_angle_graph(max_offset), directed=False, indices=index[targets], min_only=True
        )
        return np.asarray(dist, np.float64).reshape(ny, nx)

    def drop_graphs(self) -> None:
        """Free the any-angle graphs (~6 MB for a house; rebuilt when a field needs one)."""
        self._graphs.clear()

    def _any_angle_graph(self, max_offset: int) -> scipy.sparse.csr_matrix:
        key = (max_offset, id(self.navigable))
        if key not in self._graphs:
            self._graphs.clear()  # `navigable` was replaced: older graphs are stale
            self._graphs[key] = self._build_any_angle_graph(max_offset)
        return self._graphs[key]

    def _build_any_angle_graph(self, max_offset: int) -> scipy.sparse.csr_matrix:
        nav = self.navigable
        ny, nx = nav.shape
        index = np.arange(ny * nx).reshape(ny, nx)
        rows, cols, weights = [], [], []
        for a, b in _half_plane_offsets(max_offset):  # a rows (y), b columns (x)
            i1, j0, j1 = ny - a, max(0, -b), nx - max(0, b)
            if i1 <= 0 or j1 <= j0:
                continue
            ok = nav[:i1, j0:j1] & nav[a:, j0 + b : j1 + b]
            m = 2 * max(a, abs(b))
            for k in range(1, m):
                di, dj = math.floor(0.5 + k * a / m), math.floor(0.5 + k * b / m)
                ok &= nav[di : i1 + di, j0 + dj : j1 + dj]
            rows.append(index[:i1, j0:j1][ok])
            cols.append(index[a:, j0 + b : j1 + b][ok])
            weights.append(np.full(int(ok.sum()), self.cell_size_m * math.hypot(a, b)))
        return scipy.sparse.coo_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
            shape=(ny * nx, ny * nx),
        ).tocsr()

    def sample(self, field: np.ndarray, x_m: float, y_m: float) -> float:
        """Bilinear interpolation of a cell-centred field at (x, y); inf-safe."""
        c = self.cell_size_m
        fx = (x_m - self.origin_xy[0]) / c - 0.5
        fy = (y_m - self.origin_xy[1]) / c - 0.5
        j0, i0 = int(math.floor(fx)), int(math.floor(fy))
        tx, ty = fx - j0, fy - i0
        ny, nx = self.shape
        best, vals = math.inf, []
        for di, dj, w in (
            (0, 0, (1 - tx) * (1 - ty)),
            (0, 1, tx * (1 - ty)),
            (1, 0, (1 - tx) * ty),
            (1, 1, tx * ty),
        ):
            i, j = i0 + di, j0 + dj
            v = float(field[i, j]) if 0 <= i < ny and 0 <= j < nx else math.inf
            vals.append((v, w))
            if math.isfinite(v):
                cx, cy = self.cell_center(i, j)
                best = min(best, v + math.hypot(x_m - cx, y_m - cy))
        if all(math.isfinite(v) for v, _ in vals):
            return sum(v * w for v, w in vals)
        return best


def _half_plane_offsets(n: int) -> list[tuple[int, int]]:
    """Primitive grid vectors (a, b), max(|a|, |b|) <= n, one of each +-pair."""
    return [
        (a, b)
        for a in range(n + 1)
        for b in range(-n, n + 1)
        if not (a == 0 and b <= 0) and math.gcd(a, abs(b)) == 1
    ]


def _window(
    grid: NavGrid, rect: Rect, margin_m: float
) -> tuple[slice, slice, np.ndarray, np.ndarray]:
    c = grid.cell_size_m
    ny, nx = grid.shape
    x0, y0 = grid.origin_xy
    j0 = max(0, int(math.floor((rect.x0 - margin_m - x0) / c)))
    j1 = min(nx, int(math.ceil((rect.x1 + margin_m - x0) / c)) + 1)
    i0 = max(0, int(math.floor((rect.y0 - margin_m - y0) / c)))
    i1 = min(ny, int(math.ceil((rect.y1 + margin_m - y0) / c)) + 1)
    xs = x0 + (np.arange(j0, j1) + 0.5) * c
    ys = y0 + (np.arange(i0, i1) + 0.5) * c
    dx = np.maximum(np.maximum(rect.x0 - xs, 0.0), xs - rect.x1)
    dy = np.maximum(np.maximum(rect.y0 - ys, 0.0), ys - rect.y1)
    return slice(i0, i1), slice(j0, j1), dx, dy


def _within(grid: NavGrid, rect: Rect, distance_m: float) -> np.ndarray:
    out = np.zeros(grid.shape, bool)
    si, sj, dx, dy = _window(grid, rect, distance_m)
    out[si, sj] = np.hypot(dy[:, None], dx[None, :]) <= distance_m
    return out


def build_nav_grid(
    obstacles: list[Rect],
    bounds: Rect,
    agent_radius_m: float = AGENT_RADIUS_M,
    cell_size_m: float = CELL_SIZE_M,
) -> NavGrid:
    """Navigable cells inside `bounds`, at more than `agent_radius_m` from every obstacle."""
    nx = int(round(bounds.width / cell_size_m))
    ny = int(round(bounds.depth / cell_size_m))
    grid = NavGrid((bounds.x0, bounds.y0), cell_size_m, agent_radius_m, np.ones((ny, nx), bool))
    free = np.ones((ny, nx), bool)
    for rect in obstacles:
        si, sj, dx, dy = _window(grid, rect, agent_radius_m)
        free[si, sj] &= np.hypot(dy[:, None], dx[None, :]) > agent_radius_m
    # the agent's disc must stay inside the house
    xs, ys = grid.centers()
    inside_x = (xs - bounds.x0 > agent_radius_m) & (bounds.x1 - xs > agent_radius_m)
    inside_y = (ys - bounds.y0 > agent_radius_m) & (bounds.y1 - ys > agent_radius_m)
    free &= inside_y[:, None] & inside_x[None, :]
    # an opening removes free necks narrower than ~2 * NECK_RADIUS_M: the fast marching would
    # route through them, but 0.25 m moves on 30-degree headings cannot thread them
    r = int(round(NECK_RADIUS_M / cell_size_m))
    disk = np.hypot(*np.mgrid[-r : r + 1, -r : r + 1]) <= r + 1e-9
    free = scipy.ndimage.binary_opening(free, structure=disk)
    labels, n = scipy.ndimage.label(free)  # 4-connectivity, as the fast marching
    if n == 0:
        raise ValueError("the house has no navigable cell")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    grid.navigable = labels == int(np.argmax(sizes))
    return grid


# ----------------------------------------------------------------------------------------------
# kinematics


@dataclass(frozen=True)
class Pose:
    """Agent pose: position (m), yaw about +z from +x (rad), camera tilt (rad, positive up)."""

    x_m: float
    y_m: float
    yaw_rad: float
    tilt_rad: float = 0.0


def step_pose(grid: NavGrid, pose: Pose, action: int, motion: Motion) -> tuple[Pose, bool]:
    """The pose after `action`, and whether a forward move collided."""
    if action == MOVE_FORWARD:
        dx = motion.forward_m * math.cos(pose.yaw_rad)
        dy = motion.forward_m * math.sin(pose.yaw_rad)
        x, y = pose.x_m, pose.y_m
        if grid.segment_free(x, y, x + dx, y + dy):
            return Pose(x + dx, y + dy, pose.yaw_rad, pose.tilt_rad), False
        if motion.sliding:  # keep the free component of the move along the obstacle
            for sx, sy in sorted(((dx, 0.0), (0.0, dy)), key=lambda d: -abs(d[0] + d[1])):
                if abs(sx + sy) > 1e-6 and grid.segment_free(x, y, x + sx, y + sy):
                    return Pose(x + sx, y + sy, pose.yaw_rad, pose.tilt_rad), True
        return pose, True
    if action == TURN_LEFT:
        return Pose(
            pose.x_m, pose.y_m, wrap_angle(pose.yaw_rad + motion.turn_rad), pose.tilt_rad
        ), False
    if action == TURN_RIGHT:
        return Pose(
            pose.x_m, pose.y_m, wrap_angle(pose.yaw_rad - motion.turn_rad), pose.tilt_rad
        ), False
    if action in (LOOK_UP, LOOK_DOWN):
        sign = 1.0 if action == LOOK_UP else -1.0
        tilt = max(
            -motion.max_tilt_rad,
            min(motion.max_tilt_rad, pose.tilt_rad + sign * motion.tilt_step_rad),
        )
        return Pose(pose.x_m, pose.y_m, pose.yaw_rad, tilt), False
    if action == STOP:
        return pose, False
    raise ValueError(f"unknown action {action!r}; expected 0..5 ({', '.join(ACTION_NAMES)})")
