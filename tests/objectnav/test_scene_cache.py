"""Scenes are computed once: the disk store and the in-memory cache give exactly what a fresh
build gives; grouped episodes (`scene_repeat_episodes`) keep a house for K episodes."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils import seeding

from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav import scene as scene_lib
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.envs.objectnav.house import generate_house

SEED = ds.SPLIT_SEEDS["val"] + 3


@pytest.fixture
def store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """An empty scene store, and an empty in-memory cache before and after."""
    monkeypatch.setenv("XGX_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("XGX_SCENE_CACHE", raising=False)
    scene_lib.load_scene.cache_clear()
    yield scene_lib.scene_store_dir()
    scene_lib.load_scene.cache_clear()


def assert_same_scene(a: scene_lib.Scene, b: scene_lib.Scene) -> None:
    assert np.array_equal(a.grid.navigable, b.grid.navigable)
    assert (a.grid.origin_xy, a.grid.cell_size_m, a.grid.agent_radius_m) == (
        b.grid.origin_xy,
        b.grid.cell_size_m,
        b.grid.agent_radius_m,
    )
    assert a.house.objects == b.house.objects  # ids, names, footprints, parts
    assert a.house.categories_present() == b.house.categories_present()
    for category in a.house.categories_present():
        assert np.array_equal(a.goal_field(category), b.goal_field(category)), category
        assert np.array_equal(a.goal_mask(category), b.goal_mask(category)), category
    for obj_a, obj_b in zip(a.house.objects, b.house.objects, strict=True):
        assert np.array_equal(a.view_points(obj_a), b.view_points(obj_b)), obj_a.name


def test_stored_scene_equals_a_fresh_build(store: Path) -> None:
    fresh = scene_lib.build_scene(generate_house(SEED))  # lazy fields, nothing cached
    first = scene_lib.load_scene(SEED)  # built, every field computed, written
    assert (store / f"house_{SEED}.npz").exists()
    assert scene_lib.load_scene(SEED) is first  # the in-memory cache
    assert not first.grid._graphs  # every field computed: the any-angle graph is gone
    scene_lib.load_scene.cache_clear()
    stored = scene_lib.load_scene(SEED)  # read back from disk
    assert stored is not first and not stored.grid._graphs
    assert_same_scene(stored, fresh)
    assert_same_scene(first, fresh)
    # a view point mask is a fresh array: writing into it leaves the scene's intact
    obj = stored.house.objects_of(stored.house.categories_present()[0])[0]
    stored.view_points(obj)[:] = True
    assert np.array_equal(
        stored.view_points(obj), fresh.view_points(fresh.house.objects[obj.object_id])
    )


def test_a_damaged_store_file_is_built_again(store: Path) -> None:
    scene_lib.load_scene(SEED)
    path = store / f"house_{SEED}.npz"
    path.write_bytes(path.read_bytes()[:1000])  # cut short, as by a kill mid-write elsewhere
    scene_lib.load_scene.cache_clear()
    again = scene_lib.load_scene(SEED)
    assert_same_scene(again, scene_lib.build_scene(generate_house(SEED)))
    assert scene_lib.read_scene(path, SEED) is not None  # written anew


def test_store_key_names_the_generator_and_code() -> None:
    key = scene_lib.scene_store_key()
    assert key.startswith("g") and "_" in key and len(key.split("_")[1]) == 12


def _rollout(env: ObjectNavEnv, index: int) -> list[dict[str, np.ndarray]]:
    obs, _ = env.reset(options={"episode_index": index})
    frames = [obs]
    for action in (1, 2, 1, 3, 5, 1):
        frames.append(env.step(action)[0])
    return frames


def test_cached_resets_give_the_same_observations(
    small_dataset: str, store: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    kwargs = {"dataset_path": small_dataset, "camera": "48x36", "compute_coverage": False}
    monkeypatch.setenv("XGX_SCENE_CACHE", "0")  # built from scratch, no store
    plain = ObjectNavEnv(**kwargs)
    reference = [(_rollout(plain, i), plain.goal_field, plain.start_distance_m) for i in (0, 2)]
    plain.close()
    monkeypatch.delenv("XGX_SCENE_CACHE")
    for _ in ("built and stored", "read from the store"):
        scene_lib.load_scene.cache_clear()
        env = ObjectNavEnv(**kwargs)
        for i, (frames, field, start_m) in zip((0, 2), reference, strict=True):
            got = _rollout(env, i)
            assert np.array_equal(env.goal_field, field)
            assert env.start_distance_m == start_m
            for a, b in zip(got, frames, strict=True):
                assert a.keys() == b.keys()
                for key in a:
                    assert np.array_equal(a[key], b[key]), key
        env.close()


def _drawn(env: ObjectNavEnv, n: int) -> list[str]:
    env.reset(seed=7)
    assert env.episode is not None
    ids = [env.episode.episode_id]
    for _ in range(n - 1):
        env.reset()
        ids.append(env.episode.episode_id)
    return ids


def test_grouped_episodes_keep_a_house(small_dataset: str) -> None:
    episodes = ds.load(small_dataset)
    env = ObjectNavEnv(
        episodes=episodes, camera="32x24", episode_order="random", compute_coverage=False
    )
    # the default draws every episode from the whole dataset, with the env's random stream
    rng, _ = seeding.np_random(7)
    assert _drawn(env, 12) == [
        episodes[int(rng.integers(len(episodes)))].episode_id for _ in range(12)
    ]
    grouped = ObjectNavEnv(
        episodes=episodes,
        camera="32x24",
        episode_order="random",
        compute_coverage=False,
        scene_repeat_episodes=3,
    )
    by_id = {e.episode_id: e for e in episodes}
    ids = _drawn(grouped, 12)
    houses = [by_id[i].scene_seed for i in ids]
    for start in range(0, 12, 3):
        assert len(set(houses[start : start + 3])) == 1
    assert len(set(houses)) > 1
    renderer_houses = []
    grouped.reset(seed=7)
    for _ in range(5):
        renderer_houses.append(id(grouped.renderer.house))
        grouped.reset()
    assert renderer_houses[0] == renderer_houses[1] == renderer_houses[2]  # set up once
    assert _drawn(grouped, 12) == ids  # reset(seed=) restarts the groups
    env.close()
    grouped.close()


@pytest.mark.parametrize("repeat, order", [(0, "random"), (2, "sequential")])
def test_grouping_needs_random_order(small_dataset: str, repeat: int, order: str) -> None:
    with pytest.raises(ValueError, match="scene_repeat_episodes"):
        ObjectNavEnv(dataset_path=small_dataset, episode_order=order, scene_repeat_episodes=repeat)
