"""Demonstrations: what is recorded is what is loaded; chunks resume; a mismatched folder fails;
several folders load as one set, and a split loads in one pass as the subsets of the whole."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.train.demos import (
    Demos,
    DemosConfig,
    check_meta,
    chunk_path,
    count_demos,
    load_demo_groups,
    load_demos,
    meta_of,
    record,
)


def config(small_dataset: str, out: Path, **kw: object) -> DemosConfig:
    base = dict(
        expert="shortest_path",
        dataset=small_dataset,
        episodes=3,
        camera="32x32",
        out_dir=str(out),
        episodes_per_chunk=2,
        progress=False,
    )
    base.update(kw)
    return DemosConfig(**base)  # type: ignore[arg-type]


def test_demonstrations_round_trip_through_disk(small_dataset: str, tmp_path: Path) -> None:
    out = tmp_path / "demos"
    summary = record(config(small_dataset, out))
    assert summary["episodes"] == 3 and summary["expert_success"] == 1.0
    assert chunk_path(out, 0).exists() and chunk_path(out, 1).exists()

    demos = load_demos(out, success_only=False)
    assert demos.num_episodes == 3 and list(demos.episode_index) == [0, 1, 2]
    # replaying the recorded actions reproduces the recorded observations exactly
    env = ObjectNavEnv(dataset_path=small_dataset, camera="32x32")
    env.reset(seed=0)
    for e in range(3):
        obs, _ = env.reset(options={"episode_index": int(demos.episode_index[e])})
        s0, n = int(demos.episode_start[e]), int(demos.episode_len[e])
        assert demos.action[s0 + n - 1] == 0  # the expert ends with STOP
        for t in range(s0, s0 + n):
            np.testing.assert_array_equal(demos.rgb[t], obs["rgb"])
            # millimetres on disk, float16 in memory (relative error <= 0.05%)
            np.testing.assert_allclose(demos.depth[t], obs["depth"], rtol=1e-3, atol=1e-3)
            np.testing.assert_allclose(demos.gps[t], obs["gps"], atol=1e-6)
            np.testing.assert_allclose(demos.compass[t], obs["compass"], atol=1e-6)
            assert demos.objectgoal[t, 0] == obs["objectgoal"][0]
            obs, *_ = env.step(int(demos.action[t]))
    env.close()

    # resized on load: area averages of 2x2 blocks
    small = load_demos(out, image_hw=(16, 16), success_only=False)
    block = demos.rgb[5, :2, :2].astype(np.float32).mean(axis=(0, 1))
    np.testing.assert_allclose(small.rgb[5, 0, 0], np.round(block), atol=0.5)
    assert small.depth.shape == (demos.num_steps, 16, 16, 1)


def test_recording_resumes_missing_chunks_only(small_dataset: str, tmp_path: Path) -> None:
    out = tmp_path / "demos"
    record(config(small_dataset, out))
    kept = chunk_path(out, 0).stat().st_mtime_ns
    chunk_path(out, 1).unlink()  # as if killed before the second chunk was written
    summary = record(config(small_dataset, out))
    assert chunk_path(out, 0).stat().st_mtime_ns == kept
    assert chunk_path(out, 1).exists() and summary["episodes"] == 3


def test_a_folder_recorded_differently_is_refused(small_dataset: str, tmp_path: Path) -> None:
    out = tmp_path / "demos"
    record(config(small_dataset, out, episodes=2))
    with pytest.raises(SystemExit, match="camera"):
        record(config(small_dataset, out, episodes=2, camera="48x48"))
    meta = json.loads((out / "meta.json").read_text())
    assert meta["expert"] == "shortest_path"


def test_the_meta_records_the_experts_options_and_exploit_rules(
    small_dataset: str, tmp_path: Path
) -> None:
    """`--expert-option` reaches the meta, and so do the exploit rules the expert runs with, by
    the name 'default' resolves to; a folder whose rules differ is refused by name, one made
    before the rules were recorded is not."""
    pinned = meta_of(config(small_dataset, tmp_path, expert="frontier",
                            expert_option=["exploit_rules=range"]), small_dataset, 3)  # fmt: skip
    assert pinned["expert_options"] == {"exploit_rules": "range"}
    assert pinned["exploit_rules"] == "range"
    plain = meta_of(config(small_dataset, tmp_path, expert="frontier"), small_dataset, 3)
    assert "expert_options" not in plain and plain["exploit_rules"] == "clear_line"
    assert "exploit_rules" not in meta_of(config(small_dataset, tmp_path), small_dataset, 3)
    meta_file = tmp_path / "meta.json"
    with pytest.raises(SystemExit, match="expert_options"):
        check_meta(plain, pinned, meta_file)
    with pytest.raises(SystemExit, match="exploit_rules='range'"):
        check_meta({**plain, "exploit_rules": "range"}, plain, meta_file)
    check_meta({k: v for k, v in plain.items() if k != "exploit_rules"}, plain, meta_file)


def test_a_recording_can_be_extended(small_dataset: str, tmp_path: Path) -> None:
    out = tmp_path / "demos"
    record(config(small_dataset, out, episodes=2))
    summary = record(config(small_dataset, out, episodes=4))
    assert summary["episodes"] == 4 and json.loads((out / "meta.json").read_text())["episodes"] == 4


def assert_same_demos(a: Demos, b: Demos) -> None:
    for key in ("rgb", "depth", "gps", "compass", "objectgoal", "action", "teacher"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    for key in ("episode_start", "episode_len", "episode_index"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)


def test_folders_load_one_after_the_other_and_groups_are_subsets(
    small_dataset: str, tmp_path: Path
) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    record(config(small_dataset, a, episodes=4))
    record(config(small_dataset, b, episodes=3))
    both = load_demos([a, b], image_hw=(16, 16), success_only=False)
    alone = [load_demos(f, image_hw=(16, 16), success_only=False) for f in (a, b)]
    assert list(both.episode_index) == [0, 1, 2, 3, 0, 1, 2]
    assert both.num_steps == alone[0].num_steps + alone[1].num_steps
    np.testing.assert_array_equal(both.action, np.concatenate([d.action for d in alone]))
    assert count_demos([a, b], success_only=False) == 7
    assert count_demos([a, b], success_only=False, max_episodes=5) == 5
    assert list(load_demos([a, b], success_only=False, max_episodes=5).episode_index) == [
        0,
        1,
        2,
        3,
        0,
    ]
    # a train / held-out split read in one pass is the whole set's subsets, a group may be empty
    groups = [np.array([0, 2, 3, 6]), np.array([1, 4, 5]), np.zeros(0, dtype=np.int64)]
    parts = load_demo_groups([a, b], groups, (16, 16), success_only=False)
    for part, group in zip(parts, groups, strict=True):
        assert_same_demos(part, both.subset(group))
    assert parts[2].num_episodes == 0 and parts[2].rgb.shape[1:] == (16, 16, 3)
    with pytest.raises(IndexError, match="outside"):
        load_demo_groups([a, b], [np.array([7])], success_only=False)


def test_folders_of_another_camera_are_not_mixed(small_dataset: str, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    record(config(small_dataset, a, episodes=2))
    b.mkdir()
    meta = json.loads((a / "meta.json").read_text())
    (b / "meta.json").write_text(json.dumps({**meta, "camera": "64x64"}))
    chunk_path(b, 0).write_bytes(chunk_path(a, 0).read_bytes())
    with pytest.raises(ValueError, match="camera '64x64' differs"):
        load_demos([a, b])
