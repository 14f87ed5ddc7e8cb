"""The Segmenter plug-ins: ground-truth pass-through, external detector, loading, the agent."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from perception_testkit import tiny_config, tiny_frames

from xgx.agents.registry import make_agent
from xgx.envs.objectnav import dataset as ds
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.perception.external import Detection, DetectorSegmenter, load_segmenter
from xgx.perception.segmenter import GroundTruthSegmenter, LearnedSegmenter
from xgx.train.segmenter import train


@pytest.fixture(scope="module")
def env() -> Any:
    episodes, _ = ds.make_episodes("val", 1, 2, ds.SamplingRules(last_mile=True))
    e = ObjectNavEnv(episodes=episodes, camera="32x32", compute_coverage=False)
    yield e
    e.close()


def test_ground_truth_pass_through_matches_the_semantic_observation(env: Any) -> None:
    gt = GroundTruthSegmenter(env)
    obs, _ = env.reset(seed=0)
    for action in (2, 1, 5):  # turn, move, look down: the pose (and tilt) changes
        assert np.array_equal(gt.predict(obs["rgb"], obs["depth"]), obs["semantic"])
        obs, *_ = env.step(action)
    assert np.array_equal(gt.predict(obs["rgb"], obs["depth"]), obs["semantic"])
    with pytest.raises(RuntimeError, match="current frame"):
        gt.predict(np.zeros_like(obs["rgb"]), obs["depth"])


def test_detector_segmenter_maps_labels_and_keeps_the_best_score() -> None:
    a = np.zeros((4, 6), bool)
    a[:, :4] = True
    b = np.zeros((4, 6), bool)
    b[:, 2:] = True

    def detect(rgb: np.ndarray) -> list[Detection]:
        return [
            Detection("couch", 0.9, a),
            Detection("chair", 0.6, b),  # overlaps the couch: the couch wins there
            Detection("dog", 0.99, b),  # not an ObjectNav category
            Detection("tv", 0.3, b),  # below the threshold
        ]

    seg = DetectorSegmenter(detect, threshold=0.5).predict(np.zeros((4, 6, 3), np.uint8), None)  # type: ignore[arg-type]
    assert (seg[:, :4] == 5).all()  # sofa
    assert (seg[:, 4:] == 0).all()  # chair
    with pytest.raises(ValueError, match="unknown categories"):
        DetectorSegmenter(detect, label_map={"couch": "settee"})


def make_fake_segmenter(category: int = 3) -> Any:
    """A `module:factory` target for `load_segmenter` (this test module)."""

    class Constant:
        def predict(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
            return np.full(rgb.shape[:2], category, np.int32)

    return Constant()


def test_load_segmenter_takes_a_factory_or_rejects_a_bad_spec() -> None:
    seg = load_segmenter("test_segmenters:make_fake_segmenter", category=2)
    assert (seg.predict(np.zeros((2, 3, 3), np.uint8), np.zeros((2, 3))) == 2).all()
    with pytest.raises(ValueError, match="neither"):
        load_segmenter("no_colon_here")


def test_learned_last_mile_agent_uses_the_checkpoint(env: Any, tmp_path: Path) -> None:
    train(tiny_config(2), tiny_frames(), None, tmp_path)
    ckpt = str(tmp_path / "latest.pt")
    agent: Any = make_agent("exploit_lastmile_learned", env, checkpoint=ckpt, threshold=0.3)
    assert isinstance(agent.segmenter, LearnedSegmenter) and agent.segmenter.threshold == 0.3
    obs, _ = env.reset(seed=0)
    agent.reset()
    assert 0 <= agent.act(obs) <= 5
    with pytest.raises(ValueError, match="exactly one"):
        make_agent("exploit_lastmile_learned", env)
    with pytest.raises(ValueError, match="unknown option"):
        make_agent("exploit_lastmile_learned", env, checkpoint=ckpt, no_such_option=1)


def test_small_components_are_dropped_per_category() -> None:
    from xgx.perception.segmenter import drop_small_components

    m = np.full((8, 8), -1, np.int32)
    m[0:2, 0:1] = 3  # 2 pixels of toilet: speckle
    m[4:8, 4:8] = 3  # 16 pixels of toilet
    m[0:3, 5:8] = 1  # 9 pixels of bed
    out = drop_small_components(m, 5)
    assert (out[0:2, 0] == -1).all() and (out[4:8, 4:8] == 3).all() and (out[0:3, 5:8] == 1).all()
    assert (drop_small_components(m, 10)[0:3, 5:8] == -1).all()
    assert np.array_equal(drop_small_components(m, 0), m)


def test_learned_goal_probability_is_the_goal_class_softmax() -> None:
    """What the goal evidence reads from the learned segmenter: P(goal) per pixel."""
    import torch

    from xgx.perception.interface import goal_confidence
    from xgx.perception.model import ModelConfig, RedNetLite

    torch.manual_seed(0)
    seg = LearnedSegmenter(RedNetLite(ModelConfig()), (32, 32))
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 4.0, (32, 32, 1)).astype(np.float32)
    p = goal_confidence(seg, rgb, depth, 3)
    probs = seg.probabilities(rgb, depth)[0].numpy()
    assert p.dtype == np.float32 and p.shape == (32, 32)
    assert np.allclose(p, probs[4]) and not np.allclose(p, probs[3])  # class 4 is category 3
    assert GroundTruthSegmenter.label_confidence == 1.0  # the ground truth is certain
    # a frame of another resolution (resized by 1.5 and 1.25): the goal's channel alone,
    # resized, is the same numbers as every class resized
    rgb = rng.integers(0, 256, (48, 40, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 4.0, (48, 40, 1)).astype(np.float32)
    whole = seg.probabilities(rgb, depth)[0].numpy()
    assert np.array_equal(goal_confidence(seg, rgb, depth, 3), whole[4])
    assert np.array_equal(seg.probabilities(rgb, depth, [4, 1])[0].numpy(), whole[[4, 1]])


def test_labels_of_another_resolution_are_made_at_the_networks_and_resized() -> None:
    """At another resolution the labels are the top class of the resized probabilities, as
    before (a nearest resize only repeats pixels), and the region filter counts the network's
    pixels: a frame 5x the network's size, each pixel repeated (which the input resize undoes
    exactly), gets the 32x32 labels repeated, filter included."""
    import torch

    from xgx.perception.labels import OTHER, to_category
    from xgx.perception.model import ModelConfig, RedNetLite
    from xgx.perception.segmenter import drop_small_components

    torch.manual_seed(0)
    rng = np.random.default_rng(1)
    seg = LearnedSegmenter(RedNetLite(ModelConfig()), (32, 32), threshold=0.2)
    for hw in [(32, 32), (48, 40), (120, 160)]:
        rgb = rng.integers(0, 256, (2, *hw, 3), dtype=np.uint8)
        depth = rng.uniform(0.5, 4.0, (2, *hw, 1)).astype(np.float32)
        top, classes = seg.probabilities(rgb, depth).max(dim=1)
        by_hand = to_category(classes.numpy())
        by_hand[top.numpy() < 0.2] = OTHER
        labels = seg.predict_batch(rgb, depth)
        assert labels.dtype == np.int32 and labels.shape == (2, *hw)
        assert np.array_equal(labels, by_hand), hw

    def repeat(a: np.ndarray) -> np.ndarray:
        return np.repeat(np.repeat(a, 5, 1), 5, 2)

    rgb = rng.integers(0, 256, (1, 32, 32, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 4.0, (1, 32, 32, 1)).astype(np.float32)
    small = seg.predict_batch(rgb, depth)
    assert np.array_equal(seg.predict_batch(repeat(rgb), repeat(depth)), repeat(small))
    seg.min_component_pixels = 6
    filtered = seg.predict_batch(rgb, depth)
    assert np.array_equal(filtered[0], drop_small_components(small[0], 6))
    assert not np.array_equal(filtered, small)  # the filter drops regions of < 6 pixels here
    assert np.array_equal(seg.predict_batch(repeat(rgb), repeat(depth)), repeat(filtered))


def test_a_checkpoints_network_runs_frozen_with_the_same_numbers(tmp_path: Path) -> None:
    """`runtime="torchscript"` runs the network as a frozen trace on CPU (one per input shape):
    the probabilities bit for bit those of the eager network; a segmenter around a network that
    may still train is not frozen."""
    import torch

    train(tiny_config(2), tiny_frames(), None, tmp_path)
    frozen = LearnedSegmenter.from_checkpoint(tmp_path / "latest.pt", runtime="torchscript")
    eager = LearnedSegmenter.from_checkpoint(tmp_path / "latest.pt", runtime="eager")
    assert frozen.frozen and frozen.runtime == "torchscript" and not eager.frozen
    assert not LearnedSegmenter(frozen.model, frozen.input_hw).frozen
    assert LearnedSegmenter(frozen.model, frozen.input_hw, frozen=True).runtime == "torchscript"
    rng = np.random.default_rng(1)
    h, w = frozen.input_hw
    for batch in (1, 1, 3):
        rgb = rng.integers(0, 256, (batch, h, w, 3), dtype=np.uint8)
        depth = rng.uniform(0.0, 6.0, (batch, h, w)).astype(np.float32)
        assert torch.equal(frozen.probabilities(rgb, depth), eager.probabilities(rgb, depth))
        assert np.array_equal(frozen.predict_batch(rgb, depth), eager.predict_batch(rgb, depth))
    assert sorted(frozen._traces) == [(1, 3, h, w), (3, 3, h, w)]  # made once per shape
    assert not eager._traces


def test_onnx_runtime_gives_the_eager_networks_numbers_within_float_rounding(
    tmp_path: Path,
) -> None:
    """`runtime="onnxruntime"`: the network exported to ONNX once per input shape and run by ONNX
    Runtime; logits within 1e-4 of the eager network's, the same labels on random frames, the
    calibration applied after it as after the others; an unknown runtime is a one-line error,
    and so is a runtime for an external segmenter."""
    import torch

    from xgx.perception.segmenter import DEFAULT_RUNTIME, to_tensors

    train(tiny_config(2), tiny_frames(), None, tmp_path)
    path = tmp_path / "latest.pt"
    onnx = LearnedSegmenter.from_checkpoint(path)  # the default
    eager = LearnedSegmenter.from_checkpoint(path, runtime="eager")
    assert onnx.runtime == "onnxruntime" == DEFAULT_RUNTIME and onnx.frozen
    rng = np.random.default_rng(2)
    h, w = onnx.input_hw
    for batch in (1, 2, 1):
        rgb = rng.integers(0, 256, (batch, h, w, 3), dtype=np.uint8)
        depth = rng.uniform(0.0, 6.0, (batch, h, w)).astype(np.float32)
        r, d = to_tensors(rgb, depth)
        with torch.no_grad():
            got, want = onnx.network(r, d), eager.network(r, d)
        assert got.shape == want.shape and got.dtype == torch.float32
        assert torch.allclose(got, want, atol=1e-4, rtol=0)
        assert torch.allclose(
            onnx.probabilities(rgb, depth), eager.probabilities(rgb, depth), atol=1e-5
        )
        assert np.array_equal(onnx.predict_batch(rgb, depth), eager.predict_batch(rgb, depth))
    assert sorted(onnx._traces) == [(1, 3, h, w), (2, 3, h, w)]
    with pytest.raises(
        ValueError,
        match="segmenter runtime must be one of eager, torchscript, onnxruntime; got 'tvm'",
    ):
        load_segmenter(str(path), runtime="tvm")
    assert isinstance(load_segmenter(str(path), runtime="onnxruntime"), LearnedSegmenter)
    with pytest.raises(ValueError, match="applies to a .pt checkpoint only"):
        load_segmenter("test_segmenters:make_fake_segmenter", runtime="onnxruntime")
