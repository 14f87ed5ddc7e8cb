"""The label mapping between render ids and ObjectNav categories, checked on rendered frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from xgx.envs.objectnav.house import FURNITURE, House, HouseObject, Part, Rect, Room, wall_parts
from xgx.envs.objectnav.render import HouseRenderer
from xgx.perception.labels import CLASS_NAMES, NUM_CLASSES, OTHER, to_category, to_class
from xgx.task.camera import Camera
from xgx.task.spec import CATEGORIES, CATEGORY_ID


def one_object_house(category: str | None) -> House:
    """A 6 x 6 m room with a 1 m box of `category` centred at (3, 4.5)."""
    rect = Rect(0.0, 0.0, 6.0, 6.0)
    rooms = [Room(0, "living_room", rect, (0.6, 0.5, 0.4, 1.0), (0.7, 0.7, 0.7, 1.0), "wood")]
    box = Rect(2.5, 4.0, 3.5, 5.0)
    part = Part("box", (3.0, 4.5, 0.5), (0.5, 0.5, 0.5), (0.3, 0.3, 0.8, 1.0))
    obj = HouseObject(0, "box", category, 0, box, 1.0, [part])
    return House(-1, 6.0, 6.0, rooms, [], wall_parts(rooms, [], (0.4, 0.3, 0.2, 1.0)), [obj])


def test_classes_are_categories_shifted_by_one() -> None:
    ids = np.array([[OTHER, 0, 1], [2, 3, 4], [5, 5, OTHER]])
    classes = to_class(ids)
    assert classes.dtype == np.int64 and classes.min() == 0 and classes.max() == NUM_CLASSES - 1
    assert np.array_equal(to_category(classes), ids)
    assert CLASS_NAMES[0] == "other"
    for name, k in CATEGORY_ID.items():  # HM3D order: chair 0, bed 1, ..., sofa 5
        assert CLASS_NAMES[to_class(np.array(k))] == name
    assert CATEGORIES == ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")


def test_out_of_range_ids_are_rejected() -> None:
    with pytest.raises(ValueError):
        to_class(np.array([6]))
    with pytest.raises(ValueError):
        to_class(np.array([-2]))
    with pytest.raises(ValueError):
        to_category(np.array([7]))


def test_furniture_kinds_map_to_their_category() -> None:
    assert FURNITURE["armchair"][0] == "chair" and FURNITURE["monitor"][0] == "tv_monitor"
    assert (
        FURNITURE["tv"][0] == "tv_monitor"
        and FURNITURE["table" if "table" in FURNITURE else "desk"][0] is None
    )


@pytest.mark.parametrize("category", [*CATEGORIES, None])
def test_rendered_object_pixels_carry_its_category(category: str | None) -> None:
    renderer = HouseRenderer(Camera(width=32, height=32))
    try:
        renderer.set_house(one_object_house(category))
        frame = renderer.render(3.0, 2.0, math.pi / 2)  # looking north at the box, 2.0 m away
    finally:
        renderer.close()
    expected = OTHER if category is None else CATEGORY_ID[category]
    centre = frame.semantic[16, 16]
    assert centre == expected
    assert CLASS_NAMES[int(to_class(centre))] == ("other" if category is None else category)
    labelled = frame.semantic != OTHER
    if category is None:
        assert not labelled.any()
    else:
        # the box spans about 1 m at 1.5 m (its front face): a central block, nothing else
        assert 0.05 < labelled.mean() < 0.6
        assert set(np.unique(frame.semantic)) == {OTHER, expected}
