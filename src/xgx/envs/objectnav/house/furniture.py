"""Furniture builders: each object category and distractor as several MuJoCo primitives.

A builder takes a random generator and the footprint (width, depth: metres, in the object's own
frame) and returns its parts and height. Colours come from palettes shared across categories,
so no category has a unique colour; shapes make objects recognisable.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from xgx.envs.objectnav.house.types import RGBA

WOODS: list[RGBA] = [
    (0.55, 0.38, 0.22, 1),
    (0.42, 0.27, 0.15, 1),
    (0.70, 0.55, 0.36, 1),
    (0.30, 0.20, 0.13, 1),
    (0.78, 0.66, 0.48, 1),
]
FABRICS: list[RGBA] = [
    (0.45, 0.47, 0.50, 1),
    (0.20, 0.30, 0.55, 1),
    (0.30, 0.45, 0.32, 1),
    (0.62, 0.20, 0.18, 1),
    (0.80, 0.72, 0.58, 1),
    (0.45, 0.32, 0.25, 1),
    (0.78, 0.60, 0.20, 1),
    (0.25, 0.25, 0.28, 1),
    (0.18, 0.45, 0.16, 1),  # the greens of plant leaves, on purpose
    (0.25, 0.55, 0.22, 1),
]
PAINTS: list[RGBA] = [
    (0.92, 0.92, 0.90, 1),
    (0.85, 0.80, 0.70, 1),
    (0.70, 0.78, 0.82, 1),
    (0.80, 0.85, 0.75, 1),
    (0.88, 0.76, 0.70, 1),
    (0.60, 0.62, 0.66, 1),
    (0.75, 0.70, 0.85, 1),
]
WHITES: list[RGBA] = [(0.95, 0.95, 0.95, 1), (0.90, 0.90, 0.86, 1), (0.85, 0.87, 0.90, 1)]
SCREEN: RGBA = (0.05, 0.07, 0.12, 1.0)
DARKS: list[RGBA] = [(0.08, 0.08, 0.09, 1), (0.15, 0.15, 0.17, 1), (0.25, 0.25, 0.27, 1), SCREEN]
FLOORS: dict[str, list[RGBA]] = {
    "wood": [(0.60, 0.45, 0.30, 1), (0.48, 0.34, 0.22, 1), (0.72, 0.60, 0.45, 1)],
    "tile": [(0.85, 0.85, 0.82, 1), (0.70, 0.72, 0.75, 1), (0.80, 0.74, 0.66, 1)],
    "carpet": [(0.50, 0.45, 0.42, 1), (0.35, 0.40, 0.48, 1), (0.55, 0.52, 0.40, 1)],
}
GREENS: list[RGBA] = [(0.18, 0.45, 0.16, 1), (0.25, 0.55, 0.22, 1)]
POTS: list[RGBA] = [(0.70, 0.55, 0.36, 1), WHITES[1], DARKS[2]]  # shared with furniture


def pick(rng: np.random.Generator, items: list[RGBA]) -> RGBA:
    return items[int(rng.integers(len(items)))]


# ----------------------------------------------------------------------------------------------
# object builders: local frame x right, y forward (the object's front), z up, origin at the
# floor centre of the footprint; `w` is the width along x, `d` the depth along y.


@dataclass(frozen=True)
class _Local:
    kind: str
    pos: tuple[float, float, float]
    size: tuple[float, float, float]
    rgba: RGBA


def _box(x: float, y: float, z: float, hx: float, hy: float, hz: float, rgba: RGBA) -> _Local:
    return _Local("box", (x, y, z), (hx, hy, hz), rgba)


def _cyl(x: float, y: float, z0: float, z1: float, r: float, rgba: RGBA) -> _Local:
    return _Local("cylinder", (x, y, 0.5 * (z0 + z1)), (r, 0.5 * (z1 - z0), 0.0), rgba)


def _ell(x: float, y: float, z: float, a: float, b: float, c: float, rgba: RGBA) -> _Local:
    return _Local("ellipsoid", (x, y, z), (a, b, c), rgba)


Builder = Callable[[np.random.Generator, float, float], tuple[list[_Local], float]]


def build_chair(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    wood, seat = pick(rng, WOODS), pick(rng, FABRICS + WOODS)
    seat_z, leg = 0.46, 0.022
    parts = [_box(0, 0, seat_z, w / 2, d / 2, 0.03, seat)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(
                _cyl(sx * (w / 2 - 0.04), sy * (d / 2 - 0.04), 0, seat_z - 0.03, leg, wood)
            )
    parts.append(_box(0, -d / 2 + 0.03, 0.72, w / 2, 0.025, 0.22, seat))
    return parts, 0.94


def build_armchair(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    fabric = pick(rng, FABRICS)
    return [
        _box(0, 0.05, 0.22, w / 2 - 0.12, d / 2 - 0.05, 0.2, fabric),
        _box(0, -d / 2 + 0.1, 0.45, w / 2, 0.1, 0.42, fabric),
        _box(-w / 2 + 0.06, 0.05, 0.3, 0.06, d / 2 - 0.05, 0.3, fabric),
        _box(w / 2 - 0.06, 0.05, 0.3, 0.06, d / 2 - 0.05, 0.3, fabric),
    ], 0.87


def build_bed(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    wood, sheet, blanket = pick(rng, WOODS), pick(rng, WHITES), pick(rng, FABRICS)
    parts = [
        _box(0, 0, 0.15, w / 2, d / 2, 0.15, wood),
        _box(0, 0.02, 0.38, w / 2 - 0.03, d / 2 - 0.05, 0.08, sheet),
        _box(0, 0.2, 0.47, w / 2 - 0.01, d / 2 - 0.38, 0.02, blanket),
        _box(0, -d / 2 + 0.03, 0.5, w / 2, 0.03, 0.5, wood),
    ]
    n_pillows = 2 if w > 1.2 else 1
    for k in range(n_pillows):
        x = 0.0 if n_pillows == 1 else (-1 + 2 * k) * w / 4
        parts.append(_ell(x, -d / 2 + 0.28, 0.5, min(0.3, w / 4), 0.14, 0.07, sheet))
    return parts, 1.0


def build_sofa(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    fabric, cushion = pick(rng, FABRICS), pick(rng, FABRICS)
    arm = 0.18
    parts = [
        _box(0, 0.05, 0.22, w / 2, d / 2 - 0.05, 0.16, fabric),
        _box(0, -d / 2 + 0.1, 0.55, w / 2, 0.1, 0.3, fabric),
        _box(-w / 2 + arm / 2, 0.05, 0.4, arm / 2, d / 2 - 0.05, 0.2, fabric),
        _box(w / 2 - arm / 2, 0.05, 0.4, arm / 2, d / 2 - 0.05, 0.2, fabric),
    ]
    n = 2 if w < 1.9 else 3
    cw = (w - 2 * arm) / n
    for k in range(n):
        x = -w / 2 + arm + cw * (k + 0.5)
        parts.append(_box(x, 0.1, 0.43, cw / 2 - 0.01, d / 2 - 0.15, 0.05, cushion))
    return parts, 0.85


def build_toilet(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    white = pick(rng, WHITES)
    return [
        _cyl(0, 0.08, 0, 0.3, 0.13, white),
        _ell(0, 0.1, 0.33, w / 2 - 0.02, 0.26, 0.1, white),
        _ell(0, 0.1, 0.43, w / 2 - 0.01, 0.25, 0.025, white),
        _box(0, -d / 2 + 0.1, 0.62, w / 2, 0.1, 0.2, white),
    ], 0.82


def build_plant(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    pot, leaf = pick(rng, POTS), pick(rng, GREENS)
    # every part stays inside the footprint (half-size `h`): leaves that overhung it by 0.15 m
    # poked through the wall behind a plant in a corner (generator v5)
    h, pot_h = 0.5 * min(w, d), float(rng.uniform(0.28, 0.4))
    r = h - 0.1
    top = float(rng.uniform(0.8, 1.4))
    parts = [
        _cyl(0, 0, 0, pot_h, r, pot),
        _cyl(0, 0, pot_h, pot_h + 0.02, r - 0.02, WOODS[3]),
        _cyl(0, 0, pot_h, top - 0.15, 0.025, WOODS[1]),
        _ell(0, 0, top - 0.2, h - 0.01, h - 0.01, 0.22, leaf),
        _ell(0.03, -0.02, pot_h + 0.3, h - 0.04, h - 0.06, 0.14, leaf),
    ]
    return parts, top


def build_tv(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    """A screen on a small stand; stands on a cabinet or desk (`z` offset applied by the caller)."""
    frame, screen = pick(rng, DARKS), SCREEN
    h = 0.56 * w
    return [
        _box(0, 0, 0.01, 0.15, 0.08, 0.01, frame),
        _box(0, -0.01, 0.08, 0.025, 0.02, 0.07, frame),
        _box(0, 0, 0.15 + h / 2, w / 2, 0.025, h / 2, frame),
        _box(0, 0.02, 0.15 + h / 2, w / 2 - 0.03, 0.008, h / 2 - 0.03, screen),
    ], 0.15 + h


def build_table(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    wood = pick(rng, WOODS + WHITES)
    h = 0.75 if d > 0.6 else 0.42
    parts = [_box(0, 0, h - 0.02, w / 2, d / 2, 0.02, wood)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(
                _box(
                    sx * (w / 2 - 0.05),
                    sy * (d / 2 - 0.05),
                    (h - 0.04) / 2,
                    0.025,
                    0.025,
                    (h - 0.04) / 2,
                    wood,
                )
            )
    return parts, h


def build_desk(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    wood = pick(rng, WOODS + WHITES + DARKS)
    return [
        _box(0, 0, 0.73, w / 2, d / 2, 0.02, wood),
        _box(-w / 2 + 0.02, 0, 0.36, 0.02, d / 2 - 0.02, 0.36, wood),
        _box(w / 2 - 0.02, 0, 0.36, 0.02, d / 2 - 0.02, 0.36, wood),
        _box(0, -d / 2 + 0.02, 0.45, w / 2 - 0.04, 0.01, 0.25, wood),
    ], 0.75


def _cabinet(h: float) -> Builder:
    def build(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
        body, knob = pick(rng, WOODS + WHITES + PAINTS), pick(rng, DARKS)
        parts = [_box(0, 0, h / 2, w / 2, d / 2, h / 2, body)]
        if w > 0.7:
            parts.append(_box(0, d / 2, h / 2, 0.005, 0.005, h / 2 - 0.03, knob))
        parts += [
            _box(sx * 0.08, d / 2 + 0.01, h * 0.75, 0.015, 0.01, 0.04, knob) for sx in (-1, 1)
        ]
        return parts, h

    return build


def build_shelf(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    wood, h = pick(rng, WOODS + WHITES), float(rng.uniform(1.4, 1.9))
    parts = [
        _box(-w / 2 + 0.015, 0, h / 2, 0.015, d / 2, h / 2, wood),
        _box(w / 2 - 0.015, 0, h / 2, 0.015, d / 2, h / 2, wood),
        _box(0, -d / 2 + 0.01, h / 2, w / 2, 0.01, h / 2, wood),
    ]
    n = 4
    for k in range(n):
        z = 0.05 + k * (h - 0.1) / (n - 1)
        parts.append(_box(0, 0, z, w / 2 - 0.03, d / 2, 0.015, wood))
        if k < n - 1:
            bw = float(rng.uniform(0.2, w / 2 - 0.1))
            parts.append(_box(-w / 4, 0, z + 0.13, bw / 2, d / 2 - 0.04, 0.11, pick(rng, FABRICS)))
    return parts, h


def build_counter(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    body, top = pick(rng, WOODS + WHITES + PAINTS), pick(rng, DARKS + WHITES)
    return [
        _box(0, -0.02, 0.43, w / 2, d / 2 - 0.02, 0.43, body),
        _box(0, 0, 0.88, w / 2, d / 2, 0.02, top),
        _box(0, d / 2 - 0.02, 0.6, w / 2 - 0.05, 0.005, 0.005, pick(rng, DARKS)),
    ], 0.9


def build_fridge(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    body = pick(rng, WHITES + DARKS)
    return [
        _box(0, 0, 0.9, w / 2, d / 2, 0.9, body),
        _box(-w / 2 + 0.06, d / 2 + 0.01, 1.15, 0.015, 0.015, 0.25, (0.6, 0.6, 0.62, 1)),
        _box(0, d / 2 + 0.002, 1.2, w / 2 - 0.01, 0.003, 0.004, (0.3, 0.3, 0.32, 1)),
    ], 1.8


def build_sink(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    body, white = pick(rng, WOODS + WHITES), pick(rng, WHITES)
    return [
        _box(0, 0, 0.4, w / 2, d / 2, 0.4, body),
        _cyl(0, 0.03, 0.8, 0.9, min(w, d) / 2 - 0.05, white),
        _box(0, -d / 2 + 0.02, 1.3, w / 2 - 0.05, 0.01, 0.3, (0.75, 0.85, 0.9, 1)),
    ], 0.9


def build_bathtub(rng: np.random.Generator, w: float, d: float) -> tuple[list[_Local], float]:
    white = pick(rng, WHITES)
    return [
        _box(0, 0, 0.28, w / 2, d / 2, 0.28, white),
        _box(0, 0, 0.5, w / 2 - 0.08, d / 2 - 0.08, 0.07, (0.7, 0.78, 0.82, 1)),
    ], 0.56


# name -> (category, builder, (w range), (d range))
FURNITURE: dict[str, tuple[str | None, Builder, tuple[float, float], tuple[float, float]]] = {
    "chair": ("chair", build_chair, (0.42, 0.5), (0.45, 0.52)),
    "armchair": ("chair", build_armchair, (0.75, 0.9), (0.75, 0.85)),
    "bed": ("bed", build_bed, (0.9, 1.6), (1.9, 2.1)),
    "sofa": ("sofa", build_sofa, (1.6, 2.3), (0.85, 0.95)),
    "toilet": ("toilet", build_toilet, (0.4, 0.45), (0.65, 0.72)),
    "plant": ("plant", build_plant, (0.35, 0.5), (0.35, 0.5)),
    "tv": ("tv_monitor", build_tv, (0.9, 1.3), (0.2, 0.2)),
    "monitor": ("tv_monitor", build_tv, (0.5, 0.62), (0.2, 0.2)),
    "dining_table": (None, build_table, (1.1, 1.6), (0.75, 0.9)),
    "coffee_table": (None, build_table, (0.9, 1.2), (0.5, 0.6)),
    "desk": (None, build_desk, (1.1, 1.4), (0.6, 0.7)),
    "nightstand": (None, _cabinet(0.55), (0.4, 0.5), (0.4, 0.45)),
    "tv_stand": (None, _cabinet(0.5), (1.3, 1.6), (0.4, 0.45)),
    "wardrobe": (None, _cabinet(2.0), (0.9, 1.4), (0.55, 0.6)),
    "cabinet": (None, _cabinet(0.9), (0.6, 1.0), (0.4, 0.5)),
    "shelf": (None, build_shelf, (0.7, 1.1), (0.3, 0.35)),
    "counter": (None, build_counter, (1.6, 2.6), (0.6, 0.62)),
    "fridge": (None, build_fridge, (0.65, 0.75), (0.65, 0.7)),
    "sink": (None, build_sink, (0.6, 0.8), (0.45, 0.5)),
    "bathtub": (None, build_bathtub, (1.5, 1.7), (0.7, 0.75)),
}


# ----------------------------------------------------------------------------------------------
# layout
