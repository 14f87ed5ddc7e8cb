"""Episode datasets: sampling rules, round trip, validation messages naming the field."""

from __future__ import annotations

import gzip
import json
import math

import numpy as np
import pytest

from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav import dataset_cli
from xgx.envs.objectnav.render import HouseRenderer
from xgx.envs.objectnav.scene import load_scene
from xgx.task.camera import camera_preset
from xgx.task.spec import CATEGORY_ID


def test_episodes_follow_sampling_rules(small_dataset: str) -> None:
    episodes = ds.load(small_dataset)
    assert len(episodes) == 8 and len({e.scene_id for e in episodes}) == 4
    for e in episodes:
        scene = load_scene(e.scene_seed)
        assert e.object_category in scene.house.categories_present()
        assert scene.grid.is_navigable(e.start_position[0], e.start_position[1])
        geo = scene.grid.sample(
            scene.goal_field(e.object_category), e.start_position[0], e.start_position[1]
        )
        assert geo == pytest.approx(e.geodesic_distance, abs=1e-3)
        assert 1.0 <= e.geodesic_distance <= 30.0
        assert e.geodesic_distance >= 1.05 * e.euclidean_distance
        assert math.isclose(math.hypot(*e.start_rotation), 1.0, abs_tol=1e-6)


def test_splits_use_disjoint_houses() -> None:
    train, _ = ds.make_episodes("train", 2, 1, ds.SamplingRules())
    val, _ = ds.make_episodes("val", 2, 1, ds.SamplingRules())
    assert not {e.scene_seed for e in train} & {e.scene_seed for e in val}


def _write(path, data) -> str:  # type: ignore[no-untyped-def]
    with gzip.open(path, "wt") as f:
        json.dump(data, f)
    return str(path)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        (
            "start_rotation",
            [0, 0, 1],
            r"episodes\[0\]\.start_rotation: expected a list of 4 numbers",
        ),
        ("start_position", [0, "a", 0], r"episodes\[0\]\.start_position: expected finite numbers"),
        ("object_category", "sink", r"episodes\[0\]\.object_category: unknown category 'sink'"),
        ("scene_seed", -3, r"episodes\[0\]\.scene_seed"),
        ("episode_id", None, r"episodes\[0\]\.episode_id: missing"),
    ],
)
def test_validate_names_the_bad_field(
    small_dataset: str, tmp_path, capsys, field, value, message
) -> None:  # type: ignore[no-untyped-def]
    with gzip.open(small_dataset, "rt") as f:
        data = json.load(f)
    if value is None:
        del data["episodes"][0][field]
    else:
        data["episodes"][0][field] = value
    bad = _write(tmp_path / "bad.json.gz", data)
    with pytest.raises(ds.DatasetError, match=message):
        ds.load(bad)
    assert dataset_cli.validate_main([bad]) == 1
    assert field in capsys.readouterr().err
    assert dataset_cli.validate_main([small_dataset]) == 0


def test_validate_rejects_missing_geodesic_and_wrong_format(small_dataset: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    with gzip.open(small_dataset, "rt") as f:
        data = json.load(f)
    del data["episodes"][1]["info"]["geodesic_distance"]
    with pytest.raises(ds.DatasetError, match=r"episodes\[1\]\.info\.geodesic_distance: missing"):
        ds.load(_write(tmp_path / "a.json.gz", data))
    data["format"] = "habitat"
    with pytest.raises(ds.DatasetError, match="format"):
        ds.load(_write(tmp_path / "b.json.gz", data))


def test_last_mile_starts_see_the_goal_nearby() -> None:
    renderer = HouseRenderer(camera_preset("128"))
    rules = ds.SamplingRules(last_mile=True)
    episodes, _ = ds.make_episodes("val", 2, 3, rules, renderer=renderer)
    assert len(episodes) >= 4
    for e in episodes:
        scene = load_scene(e.scene_seed)
        renderer.set_house(scene.house)
        frame = renderer.render(e.start_position[0], e.start_position[1], e.start_yaw_rad, 0.0)
        goal = frame.semantic == CATEGORY_ID[e.object_category]
        assert goal.any() and np.any((frame.depth_m[goal] > 0) & (frame.depth_m[goal] <= 2.5))
        assert e.last_mile and e.euclidean_distance <= 2.5 and e.geodesic_distance > 0
    renderer.close()


def test_make_cli_writes_a_valid_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "train.json.gz"
    assert (
        dataset_cli.make_main(
            ["--split", "train", "--houses", "2", "--episodes-per-house", "2", "--out", str(out)]
        )
        == 0
    )
    assert len(ds.load(out)) == 4


def test_a_saved_file_is_the_same_bytes_wherever_and_whenever_it_is_written(
    small_dataset: str, tmp_path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    """The recorded dataset sha256 identifies the episodes: no file name, time or pid inside."""
    with gzip.open(small_dataset, "rt") as f:
        data = json.load(f)
    first, second = tmp_path / "a" / "val.json.gz", tmp_path / "b" / "other_name.json.gz"
    ds.save(first, data)
    monkeypatch.setattr("time.time", lambda: 2_000_000_000.0)  # another moment
    monkeypatch.setattr("os.getpid", lambda: 99999)  # another process
    ds.save(second, data)
    assert first.read_bytes() == second.read_bytes()
    assert ds.load(second) == ds.load(small_dataset)
