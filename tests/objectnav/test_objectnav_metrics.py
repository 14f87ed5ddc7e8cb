"""Metrics against hand-computed values (docs/metrics.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from xgx.task import metrics


def test_spl_soft_spl_scov() -> None:
    assert metrics.spl(True, 4.0, 5.0) == pytest.approx(0.8)
    assert metrics.spl(True, 4.0, 3.0) == pytest.approx(1.0)
    assert metrics.spl(False, 4.0, 4.0) == 0.0
    assert metrics.soft_spl(1.0, 4.0, 8.0) == pytest.approx(0.75 * 0.5)
    assert metrics.soft_spl(6.0, 4.0, 8.0) == 0.0  # moved away: no progress
    assert metrics.scov([True, True, False], [0.2, 0.4, 0.1], [0.2, 0.2, 0.1]) == pytest.approx(
        (1 + 0.5 + 0) / 3
    )


def test_confidence_intervals() -> None:
    m, lo, hi = metrics.mean_ci95([0.0, 1.0] * 50)
    assert m == 0.5 and hi - m == pytest.approx(1.96 * np.std([0.0, 1.0] * 50, ddof=1) / 10)
    p, lo, hi = metrics.wilson_ci95(100, 100)
    assert p == 1.0 and hi == pytest.approx(1.0) and 0.95 < lo < 0.97


def test_paired_difference_over_the_common_episodes() -> None:
    a = {"1": {"spl": 0.5}, "2": {"spl": 0.2}, "3": {"spl": 0.9}, "only_a": {"spl": 1.0}}
    b = {"1": {"spl": 0.7}, "2": {"spl": 0.2}, "3": {"spl": 0.6}, "only_b": {"spl": 0.0}}
    d = metrics.paired_difference(a, b, "spl")  # differences 0.2, 0, -0.3
    half = 1.96 * float(np.std([0.2, 0.0, -0.3], ddof=1)) / math.sqrt(3)
    assert d["episodes"] == 3 and d["mean"] == pytest.approx(-0.1 / 3)
    assert d["ci95"] == pytest.approx([-0.1 / 3 - half, -0.1 / 3 + half])


def _room(n: int = 100) -> tuple[np.ndarray, np.ndarray]:
    nav = np.ones((n, n), bool)
    return nav, np.zeros_like(nav)


def test_coverage_of_one_view_is_the_fov_wedge() -> None:
    nav, occ = _room()  # 10 x 10 m of 0.1 m cells
    hfov = math.radians(79)
    cov = metrics.coverage(nav, occ, (0.0, 0.0), 0.1, [(5.0, 5.0, 0.0)], hfov, pool=1)
    wedge = 0.5 * hfov * 3.2**2
    assert cov * 100.0 == pytest.approx(wedge, rel=0.05)
    # turning round in place covers the whole disc
    spin = [(5.0, 5.0, k * math.radians(30)) for k in range(12)]
    assert metrics.coverage(nav, occ, (0.0, 0.0), 0.1, spin, hfov, pool=1) * 100 == pytest.approx(
        math.pi * 3.2**2, rel=0.03
    )


def test_coverage_respects_line_of_sight() -> None:
    nav, occ = _room()
    occ[:, 60] = True  # a wall across the room at x = 6.0-6.1 m
    nav[:, 60] = False
    seen = metrics.visible_cells(nav, occ, (0.0, 0.0), 0.1, (5.0, 5.0, 0.0), math.radians(79))
    assert seen[50, 55] and not seen[50, 65] and not seen[:, 61:].any()


def test_coverage_skipping_seen_cells_is_the_union_of_the_views() -> None:
    """`coverage` tests only the cells no earlier pose saw (`visible_cells(skip=...)`): the
    same cells as the union of every pose's full view, walls and all."""
    nav, occ = _room()
    occ[20:80, 40] = True
    nav[20:80, 40] = False
    rng = np.random.default_rng(0)
    poses = [
        (rng.uniform(1, 9), rng.uniform(1, 9), rng.uniform(-math.pi, math.pi)) for _ in range(40)
    ]
    hfov = math.radians(79)
    union = np.zeros_like(nav)
    for p in poses:
        union |= metrics.visible_cells(nav, occ, (0.0, 0.0), 0.1, p, hfov)
    assert (
        metrics.coverage(nav, occ, (0.0, 0.0), 0.1, poses, hfov, pool=1) == union.sum() / nav.sum()
    )
    seen = metrics.visible_cells(nav, occ, (0.0, 0.0), 0.1, poses[0], hfov)
    again = metrics.visible_cells(nav, occ, (0.0, 0.0), 0.1, poses[0], hfov, skip=seen)
    assert seen.any() and not again.any()
