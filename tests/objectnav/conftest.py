"""Shared fixtures for the ObjectNav tests: hand-made houses and a small episode file."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav.house import Door, House, HouseObject, Part, Rect, Room, wall_parts

GREY = (0.7, 0.7, 0.7, 1.0)


def hand_made_house(
    rects: list[Rect], doors: list[Door], objects: list[HouseObject] | None = None
) -> House:
    """A house from explicit rooms and doors (no random furniture)."""
    rooms = [
        Room(i, "living_room", r, (0.6, 0.5, 0.4, 1.0), GREY, "wood") for i, r in enumerate(rects)
    ]
    width = max(r.x1 for r in rects)
    depth = max(r.y1 for r in rects)
    return House(
        -1,
        width,
        depth,
        rooms,
        doors,
        wall_parts(rooms, doors, (0.4, 0.3, 0.2, 1.0)),
        objects or [],
    )


def box_object(
    category: str | None, rect: Rect, height_m: float, object_id: int = 0
) -> HouseObject:
    cx, cy = rect.center
    part = Part(
        "box",
        (cx, cy, height_m / 2),
        (rect.width / 2, rect.depth / 2, height_m / 2),
        (0.3, 0.3, 0.8, 1.0),
    )
    return HouseObject(object_id, "box", category, 0, rect, height_m, [part])


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory: pytest.TempPathFactory) -> str:
    """8 val episodes from 4 houses, written as json.gz."""
    episodes, goals = ds.make_episodes("val", 4, 2, ds.SamplingRules())
    path = tmp_path_factory.mktemp("objectnav") / "val_small.json.gz"
    ds.save(path, ds.to_json(episodes, goals, "val", {"houses": 4}))
    return str(path)
