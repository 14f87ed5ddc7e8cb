"""Rendering at the policy's input resolution (64x64) directly keeps the observation contract and
agrees with the reference path, rendering at 128x128 and area-downsampling 2x2 (what
`ObjectNavNet` does with a 128 camera, `image_hw` 64x64).

Measured when written, on 40 validation episodes x 6 steps (and on this file's 36 frames):
depth within 0.05 m of the block mean on 98.8% (97.3%) of the pixels whose four source pixels
are valid, median 3e-5 m (5e-5 m), the rest at depth edges inside a block; the same validity
wherever the block is all valid or all invalid; RGB within 1.1 (2.0) grey levels on average,
at most 4.3 (3.5) in a frame, the floor's checker texture aliasing differently; semantic ids equal
to one of the block's four on 99.999% (99.993%) of pixels.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from xgx.agents.composite import camera_of, exploit_lastmile
from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.eval.objectnav import run_episode
from xgx.exploit.camera import backproject
from xgx.task.spec import CATEGORIES

ACTIONS = (1, 2, 1, 5, 1, 3, 4, 1)
"""moves, turns and a look down (tilted frames) after each reset"""


def blocks(a: np.ndarray) -> np.ndarray:
    """(2H, 2W, ...) -> (H, W, 4, ...): each low-resolution pixel's four source pixels."""
    h, w = a.shape[0] // 2, a.shape[1] // 2
    b = a.reshape(h, 2, w, 2, *a.shape[2:]).swapaxes(1, 2)
    return b.reshape(h, w, 4, *a.shape[2:])


@pytest.fixture(scope="module")
def frame_pairs(small_dataset: str) -> list[tuple[dict, dict, float]]:
    """(64x64 observation, 128x128 observation, tilt) at the same poses: 4 episodes x 9."""
    episodes = ds.load(small_dataset)
    low = ObjectNavEnv(episodes=episodes, camera="64x64", compute_coverage=False)
    ref = ObjectNavEnv(episodes=episodes, camera="128", compute_coverage=False)
    pairs = []
    for i in range(0, len(episodes), 2):
        a, _ = low.reset(options={"episode_index": i})
        b, _ = ref.reset(options={"episode_index": i})
        pairs.append((a, b, low.pose.tilt_rad))
        for action in ACTIONS:
            a = low.step(action)[0]
            b = ref.step(action)[0]
            assert low.pose == ref.pose
            pairs.append((a, b, low.pose.tilt_rad))
    assert low.observation_space.contains(pairs[-1][0])
    low.close()
    ref.close()
    return pairs


def test_contract_at_64(frame_pairs: list[tuple[dict, dict, float]]) -> None:
    for low, _, _ in frame_pairs:
        assert low["rgb"].dtype == np.uint8 and low["rgb"].shape == (64, 64, 3)
        assert low["depth"].dtype == np.float32 and low["depth"].shape == (64, 64, 1)
        assert low["semantic"].dtype == np.int32 and low["semantic"].shape == (64, 64)
        d = low["depth"]
        assert not ((d > 0) & (d < 0.1)).any() and not (d > 10.0).any()  # invalid = 0
        assert set(np.unique(low["semantic"])) <= set(range(-1, len(CATEGORIES)))
        assert low["objectgoal"].dtype == np.int64 and low["gps"].dtype == np.float32


def test_64_direct_agrees_with_128_downsampled(frame_pairs: list[tuple[dict, dict, float]]) -> None:
    depth_err, rgb_err, sem_any, sem_uniform = [], [], [], []
    for low, ref, _ in frame_pairs:
        d = blocks(ref["depth"][..., 0])
        valid = (d > 0).all(-1)
        # the same validity (zero) pixels as the block's: all valid -> valid, none -> invalid
        assert (low["depth"][..., 0][valid] > 0).all()
        assert (low["depth"][..., 0][~(d > 0).any(-1)] == 0).all()
        depth_err.append(np.abs(low["depth"][..., 0] - d.mean(-1))[valid])
        rgb_err.append(np.abs(low["rgb"].astype(float) - blocks(ref["rgb"]).mean(2)).mean())
        s = blocks(ref["semantic"])
        sem_any.append((s == low["semantic"][..., None]).any(-1).mean())
        uniform = (s == s[..., :1]).all(-1)
        sem_uniform.append((low["semantic"][uniform] == s[uniform][:, 0]).mean())
    err = np.concatenate(depth_err)
    assert np.median(err) < 1e-3
    assert (err < 0.05).mean() > 0.95  # the rest: depth edges inside a block
    assert np.mean(rgb_err) < 3.0 and np.max(rgb_err) < 6.0  # grey levels (of 255)
    assert np.mean(sem_any) > 0.999 and np.min(sem_any) > 0.99
    assert np.mean(sem_uniform) > 0.999


def test_intrinsics_come_from_the_declared_camera(
    frame_pairs: list[tuple[dict, dict, float]],
) -> None:
    """Back-projected with each env's declared camera, a 64x64 pixel lands where its four
    128x128 source pixels land (same surface, same metres)."""
    low_cam = camera_of(_Spec("64x64"))
    ref_cam = camera_of(_Spec("128"))
    assert math.isclose(low_cam.fx, 32 / math.tan(math.radians(79.0) / 2))
    assert math.isclose(ref_cam.fx, 2 * low_cam.fx)
    gaps = []
    for low, ref, tilt in frame_pairs:
        d = blocks(ref["depth"][..., 0])
        flat = (d > 0).all(-1) & (d.max(-1) - d.min(-1) < 0.02)  # one surface in the block
        p_low = backproject(low["depth"], low_cam, tilt, mask=flat)
        full = np.repeat(np.repeat(flat, 2, 0), 2, 1)
        p_ref = backproject(ref["depth"], ref_cam, tilt, mask=full)
        # the block mean of the 128 points, in the same (row-major) order as the 64 ones
        order = np.argsort(_block_index(full), kind="stable")
        mean = p_ref[order].reshape(-1, 4, 3).mean(1)
        gaps.append(np.linalg.norm(p_low - mean, axis=1))
    assert np.median(np.concatenate(gaps)) < 0.01


class _Spec:
    """The camera an env of this preset declares, without rendering anything."""

    def __init__(self, preset: str) -> None:
        from xgx.task.camera import camera_preset

        self.unwrapped = self
        self.camera = camera_preset(preset)


def _block_index(full: np.ndarray) -> np.ndarray:
    """For each selected 128x128 pixel (row-major order), the row-major index of its 64x64 block."""
    v, u = np.nonzero(full)
    return (v // 2) * 64 + (u // 2)


def test_render_view_is_the_other_cameras_observation(small_dataset: str) -> None:
    episodes = ds.load(small_dataset)
    low = ObjectNavEnv(episodes=episodes, camera="64x64", compute_coverage=False)
    ref = ObjectNavEnv(episodes=episodes, camera="128", compute_coverage=False)
    for i in (0, 3):
        low.reset(options={"episode_index": i})
        b, _ = ref.reset(options={"episode_index": i})
        for action in (None, *ACTIONS[:4]):
            if action is not None:
                low.step(action)
                b = ref.step(action)[0]
            view = low.render_view("128")
            assert view.keys() == {"rgb", "depth", "semantic"}
            for key in view:
                assert np.array_equal(view[key], b[key]), key
    with pytest.raises(ValueError, match="agent's"):
        low.render_view(dataclasses.replace(low.camera, height_m=1.25))
    low.close()
    ref.close()


def test_exploit_module_reads_the_finer_camera() -> None:
    """exploit_lastmile under a 64x64 env with exploit_camera=128: the switch reads the 64x64
    frames, the module 128x128 ones (its camera, and `act` refuses depth of another size)."""
    episodes, _ = ds.make_episodes("val", 2, 2, ds.SamplingRules(last_mile=True))
    env = ObjectNavEnv(episodes=episodes, camera="64x64")
    agent = exploit_lastmile(env, exploit_camera="128")
    assert (agent.exploit.camera.width, agent.exploit.camera.height) == (128, 128)
    assert exploit_lastmile(env, exploit_camera="64x64").exploit_view is None  # the env's own
    records = [run_episode(env, agent, i) for i in range(len(episodes))]
    assert sum(r["exploit_steps"] for r in records) > 0
    assert agent.exploit.map is not None  # built from 128x128 depth
    env.close()
