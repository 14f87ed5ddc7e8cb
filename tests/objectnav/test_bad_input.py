"""Bad input at the environment, the dataset files and the `xgx` commands: one clear error each."""

from __future__ import annotations

import dataclasses
import gzip
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from xgx import cli
from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav import dataset_cli
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.envs.objectnav.scene import load_scene


@pytest.fixture(scope="module")
def env(small_dataset: str) -> Any:
    e = ObjectNavEnv(dataset_path=small_dataset, camera="128")
    yield e
    e.close()


def test_step_takes_integer_action_ids_only(env: ObjectNavEnv) -> None:
    env.reset(seed=0)
    for action in (np.int64(2), np.array(3), 2):  # numpy, 0-d (vector envs) and Python ints
        env.step(action)
    for bad in (1.5, True, "1", np.array([1]), np.float32(1.0), None):
        with pytest.raises(TypeError, match=r"not an integer action id; expected one of 0 stop"):
            env.step(bad)
    with pytest.raises(ValueError, match=r"unknown action 6; expected one of 0 stop.*5 look_down"):
        env.step(6)


def _with_start(small_dataset: str, path: Path, index: int, xy: tuple[float, float]) -> str:
    with gzip.open(small_dataset, "rt") as f:
        data = json.load(f)
    data["episodes"][index]["start_position"] = [xy[0], xy[1], 0.0]
    with gzip.open(path, "wt") as f:
        json.dump(data, f)
    return str(path)


def _in_a_wall(small_dataset: str, index: int) -> tuple[float, float]:
    seed = ds.load(small_dataset)[index].scene_seed
    wall = max(load_scene(seed).house.wall_rects(), key=lambda r: r.width * r.depth)
    return wall.center


def test_validate_fails_on_a_start_inside_a_wall_or_outside(
    small_dataset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    eps = ds.load(small_dataset)
    bad = _with_start(small_dataset, tmp_path / "wall.json.gz", 5, _in_a_wall(small_dataset, 5))
    assert dataset_cli.validate_main([bad]) == 1
    err = capsys.readouterr().err
    assert f"episodes[5]: episode {eps[5].episode_id}: start position" in err
    assert "is not navigable" in err and eps[5].scene_id in err
    out = _with_start(small_dataset, tmp_path / "out.json.gz", 0, (-5.0, -5.0))
    assert dataset_cli.validate_main([out]) == 1
    assert "episodes[0]" in capsys.readouterr().err
    assert dataset_cli.validate_main([small_dataset]) == 0


def test_reset_and_validate_share_the_check(small_dataset: str, tmp_path: Path) -> None:
    bad = _with_start(small_dataset, tmp_path / "wall.json.gz", 1, _in_a_wall(small_dataset, 1))
    episodes = ds.load(bad)
    with pytest.raises(ds.DatasetError) as at_validate:
        ds.check_starts(episodes, bad)
    e = ObjectNavEnv(episodes=episodes, camera="128")
    with pytest.raises(ds.DatasetError) as at_reset:
        e.reset(options={"episode_index": 1})
    e.close()
    assert str(at_validate.value) == f"{bad}: episodes[1]: {at_reset.value}"


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--houses", "0"], "--houses must be positive, got 0"),
        (["--houses", "-2"], "--houses must be positive, got -2"),
        (["--houses", "1", "--episodes-per-house", "0"], "--episodes-per-house must be positive"),
        (["--split", "dev"], "unknown split 'dev'"),
    ],
)
def test_dataset_make_refuses_non_positive_sizes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str], message: str
) -> None:
    out = tmp_path / "d.json.gz"
    assert cli.main(["dataset", "make", *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"xgx dataset make: {message}") and err.count("\n") == 1
    assert not out.exists()


def test_dataset_make_with_rules_that_give_no_episode_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "d.json.gz"
    args = ["--houses", "1", "--episodes-per-house", "1", "--rules.min-geodesic-m", "40"]
    assert cli.main(["dataset", "make", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("xgx dataset make: no episode in 1 houses satisfies the sampling rules")
    assert not out.exists()


def test_eval_refuses_non_positive_episodes_in_one_line(
    small_dataset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["eval", "--dataset", small_dataset, "--episodes", "-1", "--out-dir", str(tmp_path)]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert err == "xgx eval: --episodes must be positive, got -1\n"
    assert not (tmp_path / "episodes.jsonl").exists()


def test_debug_shows_the_traceback(
    small_dataset: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["eval", "--dataset", small_dataset, "--episodes", "0"]
    with pytest.raises(ValueError, match="--episodes must be positive"):
        cli.main([*args, "--debug"])
    with pytest.raises(ValueError, match="--episodes must be positive"):
        cli.main(["--debug", *args])
    monkeypatch.setenv("XGX_DEBUG", "1")
    with pytest.raises(ValueError, match="--episodes must be positive"):
        cli.main(args)
    monkeypatch.setenv("XGX_DEBUG", "0")
    assert cli.main(args) == 2
    assert capsys.readouterr().err.startswith("xgx eval: ")


def test_bad_agent_options_fail_in_one_line(
    small_dataset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["eval", "--agent", "exploit_lastmile", "--dataset", small_dataset, "--episodes", "1"]
    out = ["--out-dir", str(tmp_path), "--no-progress"]
    assert cli.main([*base, "--agent-option", "stop_measure=boxx", *out]) == 2
    assert capsys.readouterr().err == (
        "xgx eval: exploit_lastmile option 'stop_measure' must be one of 'box', 'point'; "
        "got 'boxx'\n"
    )
    assert cli.main([*base, "--agent-option", "delta=2", *out]) == 2
    assert "unknown option 'delta'; known options: " in capsys.readouterr().err
    assert not (tmp_path / "episodes.jsonl").exists()


def test_eval_validates_every_start_before_the_first_episode(
    small_dataset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    n = len(ds.load(small_dataset))
    bad = _with_start(small_dataset, tmp_path / "bad.json.gz", n - 1, (-5.0, -5.0))
    run = tmp_path / "run"
    args = ["eval", "--dataset", bad, "--episodes", "1", "--camera", "128", "--out-dir", str(run)]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith(f"xgx eval: {bad}: episodes[{n - 1}]: episode ") and "not navigable" in err
    )
    assert not run.exists()  # no episode ran


def test_a_bug_keeps_its_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(argv: list[str]) -> int:
        raise AttributeError("a genuine bug")

    monkeypatch.setattr(cli, "resolve", lambda argv: (broken, []))
    with pytest.raises(AttributeError, match="a genuine bug"):
        cli.main(["eval"])


def test_a_category_absent_from_the_house_is_named() -> None:
    from conftest import box_object, hand_made_house
    from xgx.envs.objectnav.house import Rect
    from xgx.envs.objectnav.scene import build_scene

    house = hand_made_house([Rect(0.0, 0.0, 4.0, 4.0)], [])
    house.objects = [box_object("chair", Rect(1.0, 1.0, 1.5, 1.5), 0.8)]
    scene = build_scene(house)
    start = ds.Episode("7", "house_x", 0, (3.0, 3.0, 0.0), (0.0, 0.0, 0.0, 1.0), "bed", 2.0, 2.0)
    with pytest.raises(ds.DatasetError, match=r"episode 7: no bed in .* \(it has chair\)"):
        ds.check_in_scene(start, scene)
    ds.check_in_scene(dataclasses.replace(start, object_category="chair"), scene)
