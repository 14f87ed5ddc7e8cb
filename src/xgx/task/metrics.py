"""Navigation metrics: success, SPL, softSPL, distance to goal, coverage (%Cov) and SCov.

Pure numpy; no simulator import. Formulas (docs/metrics.md):

- success S = 1 if the agent called STOP within the success distance of a goal view point.
- SPL = S * l / max(l, p), with l the start-to-goal geodesic distance and p the agent's path
  length (Anderson et al. 2018).
- softSPL = (1 - d_T / d_0) * l / max(l, p), progress clipped to [0, 1] (Habitat's SoftSPL).
- distance_to_goal = geodesic distance to the nearest view point when the episode ends.
- %Cov = fraction of the navigable area that came within 3.2 m of the agent and inside its
  horizontal field of view, with line of sight (walls and furniture taller than the camera block
  it), over all poses of the episode (paper section 5).
- SCov = mean_i S_i Cov_i^oracle / max(Cov_i, Cov_i^oracle), the oracle being a shortest-path
  follower on the same episode (paper Eq. 3).

Coverage grid: row i is y, column j is x, cell centres at origin + (index + 0.5) * cell_size_m;
poses are (x_m, y_m, yaw_rad) with yaw counter-clockwise from +x.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

COVERAGE_RANGE_M = 3.2


def spl(success: bool, geodesic_m: float, path_length_m: float) -> float:
    """Success weighted by path length, S * l / max(l, p)."""
    if not success:
        return 0.0
    return float(geodesic_m / max(geodesic_m, path_length_m, 1e-9))


def soft_spl(distance_to_goal_m: float, geodesic_m: float, path_length_m: float) -> float:
    """(1 - d_T / d_0) * l / max(l, p); progress clipped to [0, 1]."""
    if geodesic_m <= 0:
        return 1.0
    progress = min(1.0, max(0.0, 1.0 - distance_to_goal_m / geodesic_m))
    return float(progress * geodesic_m / max(geodesic_m, path_length_m))


def scov_term(success: bool, coverage: float, oracle_coverage: float) -> float:
    """One episode's term of paper Eq. 3: S * Cov_oracle / max(Cov, Cov_oracle)."""
    if not success:
        return 0.0
    denom = max(coverage, oracle_coverage)
    return 1.0 if denom <= 0 else float(oracle_coverage / denom)


def scov(
    successes: Sequence[bool], coverages: Sequence[float], oracle_coverages: Sequence[float]
) -> float:
    """SCov over episodes (paper Eq. 3)."""
    terms = [
        scov_term(s, c, o) for s, c, o in zip(successes, coverages, oracle_coverages, strict=True)
    ]
    return float(np.mean(terms)) if terms else 0.0


def pool_any(mask: np.ndarray, factor: int) -> np.ndarray:
    """Max-pool a bool (ny, nx) grid by `factor` (edges padded with False)."""
    if factor == 1:
        return mask
    ny, nx = mask.shape
    py, px = -ny % factor, -nx % factor
    padded = np.pad(mask, ((0, py), (0, px)))
    blocks = padded.reshape(padded.shape[0] // factor, factor, padded.shape[1] // factor, factor)
    return np.asarray(blocks.any(axis=(1, 3)))


def visible_cells(
    navigable: np.ndarray,
    occluder: np.ndarray,
    origin_xy: tuple[float, float],
    cell_size_m: float,
    pose: tuple[float, float, float],
    hfov_rad: float,
    range_m: float = COVERAGE_RANGE_M,
    skip: np.ndarray | None = None,
) -> np.ndarray:
    """bool (ny, nx): navigable cells within `range_m`, inside the FOV, with line of sight.
    Cells True in `skip` (bool (ny, nx), e.g. those already seen) are not tested and are
    False in the result."""
    x, y, yaw = pose
    ny, nx = navigable.shape
    c = cell_size_m
    j0 = max(0, int((x - range_m - origin_xy[0]) / c))
    j1 = min(nx, int((x + range_m - origin_xy[0]) / c) + 2)
    i0 = max(0, int((y - range_m - origin_xy[1]) / c))
    i1 = min(ny, int((y + range_m - origin_xy[1]) / c) + 2)
    out = np.zeros_like(navigable)
    if j0 >= j1 or i0 >= i1:
        return out
    window = navigable[i0:i1, j0:j1]
    if skip is not None:
        window = window & ~skip[i0:i1, j0:j1]
    ii, jj = np.nonzero(window)
    ii, jj = ii + i0, jj + j0
    cx = origin_xy[0] + (jj + 0.5) * c
    cy = origin_xy[1] + (ii + 0.5) * c
    dx, dy = cx - x, cy - y
    dist = np.hypot(dx, dy)
    bearing = np.abs((np.arctan2(dy, dx) - yaw + np.pi) % (2 * np.pi) - np.pi)
    keep = (dist <= range_m) & ((bearing <= hfov_rad / 2) | (dist < 0.5 * c))
    ii, jj, dx, dy, dist = ii[keep], jj[keep], dx[keep], dy[keep], dist[keep]
    if len(ii) == 0:
        return out
    # march each ray in half-cell steps, stopping short of the target cell itself
    n = max(2, int(math.ceil(range_m / (0.5 * c))))
    ts = (np.arange(1, n) / n)[None, :]
    frac = np.minimum(ts * range_m / np.maximum(dist[:, None], 1e-9), 1.0)
    frac = np.where(frac * dist[:, None] < dist[:, None] - 0.5 * c, frac, 0.0)
    sx = ((x + dx[:, None] * frac - origin_xy[0]) / c).astype(np.int64).clip(0, nx - 1)
    sy = ((y + dy[:, None] * frac - origin_xy[1]) / c).astype(np.int64).clip(0, ny - 1)
    blocked = occluder[sy, sx].any(axis=1)
    out[ii[~blocked], jj[~blocked]] = True
    return out


def coverage(
    navigable: np.ndarray,
    occluder: np.ndarray,
    origin_xy: tuple[float, float],
    cell_size_m: float,
    poses: Iterable[tuple[float, float, float]],
    hfov_rad: float,
    range_m: float = COVERAGE_RANGE_M,
    pool: int = 2,
) -> float:
    """%Cov as a fraction in [0, 1], on a grid pooled by `pool` (default 10 cm cells)."""
    nav = pool_any(navigable, pool)
    occ = pool_any(occluder, pool) & ~nav
    c = cell_size_m * pool
    seen = np.zeros_like(nav)
    for pose in dict.fromkeys((round(p[0], 3), round(p[1], 3), round(p[2], 3)) for p in poses):
        # cells seen already need no ray: the union is the same
        seen |= visible_cells(nav, occ, origin_xy, c, pose, hfov_rad, range_m, skip=seen)
    total = int(nav.sum())
    return float(seen.sum() / total) if total else 0.0


def mean_ci95(values: Sequence[float]) -> tuple[float, float, float]:
    """Mean and a normal-approximation 95% confidence interval (mean +- 1.96 s / sqrt(n))."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return (math.nan, math.nan, math.nan)
    m = float(v.mean())
    if v.size == 1:
        return (m, m, m)
    half = 1.96 * float(v.std(ddof=1)) / math.sqrt(v.size)
    return (m, m - half, m + half)


def paired_difference(
    a: Mapping[str, Mapping[str, Any]], b: Mapping[str, Mapping[str, Any]], key: str
) -> dict[str, Any]:
    """`b[e][key] - a[e][key]` over the episodes `e` both hold (records by episode id): the
    number of episodes, the mean and its normal 95% interval (`mean_ci95`)."""
    common = sorted(set(a) & set(b))
    mean, low, high = mean_ci95([float(b[k][key]) - float(a[k][key]) for k in common])
    return {"episodes": len(common), "mean": mean, "ci95": [low, high]}


def wilson_ci95(successes: int, n: int) -> tuple[float, float, float]:
    """Proportion and its Wilson 95% interval (well behaved at 0 and 1)."""
    if n == 0:
        return (math.nan, math.nan, math.nan)
    z, p = 1.96, successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (p, max(0.0, centre - half), min(1.0, centre + half))
