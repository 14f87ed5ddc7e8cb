"""Behaviour cloning pieces on hand-made data: inflection weights, the loss, the BPTT layout."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from xgx.algo.imitation import (
    bc_loss,
    inflection_coef,
    inflection_weights,
    inflections,
    stream_layout,
)


def test_inflection_weights_on_a_hand_made_sequence() -> None:
    # two episodes: F F F L L F STOP | F F STOP
    actions = np.array([1, 1, 1, 2, 2, 1, 0, 1, 1, 0])
    start = np.zeros(10, dtype=bool)
    start[[0, 7]] = True
    # inflections: 0 (start), 3 (F->L), 5 (L->F), 6 (F->STOP), 7 (start; STOP->F too), 9
    assert np.flatnonzero(inflections(actions, start)).tolist() == [0, 3, 5, 6, 7, 9]
    assert inflection_coef(actions, start) == pytest.approx(10 / 6)
    w = inflection_weights(actions, start, 10 / 6)
    np.testing.assert_allclose(w, [10 / 6, 1, 1, 10 / 6, 1, 10 / 6, 10 / 6, 10 / 6, 1, 10 / 6])
    # an episode start counts even when the action repeats across the boundary
    same = np.array([1, 1, 1, 1])
    assert inflections(same, np.array([True, False, True, False])).tolist() == [1, 0, 1, 0]


def test_bc_loss_is_the_weighted_cross_entropy_and_ignores_padding() -> None:
    logits = torch.log(torch.tensor([[[0.5, 0.5]], [[0.9, 0.1]], [[0.2, 0.8]]]))  # (T=3, N=1, 2)
    actions = torch.tensor([[0], [0], [0]])
    weights = torch.tensor([[2.0], [1.0], [0.0]])  # the last step is padding
    loss, stats = bc_loss(logits, actions, weights)
    expected = (2 * -math.log(0.5) + 1 * -math.log(0.9)) / 3
    assert float(loss) == pytest.approx(expected, rel=1e-6)
    # argmax: step 0 is a tie (argmax picks 0: right), step 1 right; padding not counted
    assert stats["accuracy"] == pytest.approx(1.0)
    assert stats["inflection_accuracy"] == pytest.approx(1.0)


def test_stream_layout_keeps_episodes_whole_and_pads_with_episode_starts() -> None:
    lens = np.array([3, 5, 2, 4])
    starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
    layout = stream_layout(starts, lens, num_streams=2, chunk_len=4, rng=np.random.default_rng(0))
    assert layout.step.shape[0] % 4 == 0 and layout.step.shape[1] == 2
    seen = layout.step[layout.valid]
    assert sorted(seen.tolist()) == list(range(int(lens.sum())))  # every step exactly once
    for k in range(2):
        col, valid, start = layout.step[:, k], layout.valid[:, k], layout.episode_start[:, k]
        for t in np.flatnonzero(valid & start):
            e = int(np.searchsorted(starts, col[t], side="right") - 1)
            assert col[t] == starts[e]  # episode starts are flagged at their first step
            np.testing.assert_array_equal(
                col[t : t + lens[e]], np.arange(starts[e], starts[e] + lens[e])
            )
            assert not start[t + 1 : t + lens[e]].any()
        assert start[~valid].all()  # padding never carries a hidden state
