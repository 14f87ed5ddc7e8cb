"""House generator: room counts, priors, reachability, objects made of several primitives."""

from __future__ import annotations

from collections import Counter

from xgx.envs.objectnav.house import generate_house
from xgx.envs.objectnav.scene import build_scene
from xgx.task.spec import CATEGORIES

ALLOWED_ROOMS = {
    "bed": {"bedroom"},
    "toilet": {"bathroom"},
    "sofa": {"living_room"},
    "tv_monitor": {"living_room", "bedroom", "office"},
}


def test_houses_follow_room_priors_and_stay_connected() -> None:
    rooms_seen: Counter[str] = Counter()
    categories: Counter[str] = Counter()
    for seed in range(40):
        house = generate_house(seed)
        assert 3 <= len(house.rooms) <= 8
        kinds = [r.kind for r in house.rooms]
        rooms_seen.update(kinds)
        assert kinds.count("living_room") == 1 and "bathroom" in kinds
        scene = build_scene(house)
        grid = scene.grid
        for d in house.doors:
            assert grid.is_navigable(*d.center), (seed, d)
        for room in house.rooms:  # every room has reachable floor
            i0, j0 = grid.cell_of(room.interior.x0, room.interior.y0)
            i1, j1 = grid.cell_of(room.interior.x1, room.interior.y1)
            assert grid.navigable[i0:i1, j0:j1].any(), (seed, room.kind)
        for obj in house.objects:
            assert len(obj.parts) >= 2, obj.name  # shapes, not single blocks
            if obj.category in ALLOWED_ROOMS:
                assert house.rooms[obj.room].kind in ALLOWED_ROOMS[obj.category], (seed, obj.name)
            if obj.category is not None:
                assert scene.view_points(obj).any()
        categories.update(house.categories_present())
    assert set(categories) == set(CATEGORIES)
    assert min(categories.values()) >= 30  # every category is common, so episodes can use it
    assert {"bedroom", "kitchen", "office"} <= set(rooms_seen)


def test_colours_are_shared_across_categories() -> None:
    """No category owns a colour: a detector must use shape."""
    owners: dict[tuple[float, ...], set[str]] = {}
    for seed in range(60):
        for obj in generate_house(seed).objects:
            for part in obj.parts:
                owners.setdefault(part.rgba, set()).add(obj.category or "distractor")
    for category in CATEGORIES:
        colours = [c for c, cats in owners.items() if category in cats]
        assert all(len(owners[c]) > 1 for c in colours), category


def test_every_object_part_stays_inside_its_footprint() -> None:
    """A part overhanging the footprint pokes through the wall the object stands against (plant
    leaves did by 0.15 m, generator v5): the goal was then seen, and stopped at, from the next
    room. Knobs and a toilet bowl's front overhang by up to 3.4 cm: less than the room's own 5 cm
    wall slab, so nothing reaches the other side of a wall."""
    import numpy as np

    from xgx.envs.objectnav.house import FURNITURE, WALL_HALF_THICKNESS_M

    rng = np.random.default_rng(0)
    tol = WALL_HALF_THICKNESS_M - 0.01
    for name, (_, builder, w_range, d_range) in FURNITURE.items():
        for _ in range(20):
            w, d = float(rng.uniform(*w_range)), float(rng.uniform(*d_range))
            parts, _top = builder(rng, w, d)
            for p in parts:
                hx, hy = (p.size[0], p.size[0]) if p.kind == "cylinder" else p.size[:2]
                assert abs(p.pos[0]) + hx <= w / 2 + tol, (name, p)
                assert abs(p.pos[1]) + hy <= d / 2 + tol, (name, p)
