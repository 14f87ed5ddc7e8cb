"""Behaviour cloning with inflection weighting (Habitat-Web, Ramrakhya et al. 2022).

Expert trajectories are dominated by long runs of the same action (move_forward x 10); a policy
that copies the previous action is then right most of the time and wrong exactly where it
matters. Inflection weighting up-weights the steps whose action differs from the previous one
(an "inflection"; the first step of an episode counts as one) by a coefficient, by default the
dataset's total steps divided by its inflections, so that both kinds of step weigh the same in
total. The loss is the weighted mean cross-entropy of the expert's action.

Episodes are laid out for truncated back-propagation through time: `stream_layout` deals
shuffled episodes onto N parallel streams played back to back, and training walks the streams
T steps at a time, carrying the GRU state across chunks (detached) and resetting it at each
episode start, as rollouts do in RL. Shapes are time-major (T, N).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F


def inflections(actions: np.ndarray, episode_start: np.ndarray) -> np.ndarray:
    """(S,) bool: the action differs from the previous step's, or the step starts an episode."""
    actions = np.asarray(actions)
    start = np.asarray(episode_start, dtype=bool)
    changed = np.ones(actions.shape, dtype=bool)
    changed[1:] = actions[1:] != actions[:-1]
    return changed | start


def inflection_coef(actions: np.ndarray, episode_start: np.ndarray) -> float:
    """Total steps / inflection steps (Habitat-Web's default coefficient)."""
    n = int(inflections(actions, episode_start).sum())
    return float(len(actions)) / max(n, 1)


def inflection_weights(actions: np.ndarray, episode_start: np.ndarray, coef: float) -> np.ndarray:
    """(S,) float32 weights: `coef` at inflections, 1 elsewhere."""
    return np.where(inflections(actions, episode_start), coef, 1.0).astype(np.float32)


def bc_loss(
    logits: torch.Tensor, actions: torch.Tensor, weights: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """Weighted cross-entropy of expert `actions` (T, N) under `logits` (T, N, A).

    `weights` (T, N) are the inflection weights, 0 on padding and on steps that are no target
    (whose cross-entropy may be infinite: an action the head forbids). Returns the loss and
    stats: `loss`, `accuracy` (argmax == expert on weighted steps), `inflection_accuracy`.
    """
    w = weights.flatten()
    ce = F.cross_entropy(logits.flatten(0, 1), actions.flatten(), reduction="none")
    ce = torch.where(w > 0, ce, torch.zeros_like(ce))
    loss = (ce * w).sum() / w.sum().clamp_min(1e-8)
    with torch.no_grad():
        real = w > 0
        right = (logits.flatten(0, 1).argmax(-1) == actions.flatten()) & real
        upweighted = (w > 1.0) & real
        stats = {
            "loss": float(loss),
            "accuracy": float(right.sum()) / max(int(real.sum()), 1),
            "inflection_accuracy": float((right & upweighted).sum())
            / max(int(upweighted.sum()), 1),
        }
    return loss, stats


@dataclass
class StreamLayout:
    """Episodes dealt onto N streams for truncated BPTT; every array is (L, N), L the longest
    stream rounded up to a multiple of the chunk length."""

    step: np.ndarray
    """int64 index of the demonstration step (0 on padding)"""
    valid: np.ndarray
    """bool: a real step (False on padding)"""
    episode_start: np.ndarray
    """bool: the step starts an episode (padding starts one too, so no state leaks)"""

    @property
    def num_chunks(self) -> int:
        return 0 if self.step.size == 0 else self.step.shape[0]


def stream_layout(
    episode_start: np.ndarray,
    episode_len: np.ndarray,
    num_streams: int,
    chunk_len: int,
    rng: np.random.Generator | None,
) -> StreamLayout:
    """Deal episodes (shuffled by `rng`, in order if None) onto `num_streams` streams, each
    episode to the currently shortest stream; pad every stream to the same length."""
    order = np.arange(len(episode_len)) if rng is None else rng.permutation(len(episode_len))
    streams: list[list[int]] = [[] for _ in range(num_streams)]
    lengths = np.zeros(num_streams, dtype=np.int64)
    for e in order:
        k = int(np.argmin(lengths))
        streams[k].append(int(e))
        lengths[k] += int(episode_len[e])
    total = int(lengths.max()) if len(order) else 0
    total = -(-total // chunk_len) * chunk_len
    step = np.zeros((total, num_streams), dtype=np.int64)
    valid = np.zeros((total, num_streams), dtype=bool)
    start = np.ones((total, num_streams), dtype=bool)
    for k, episodes in enumerate(streams):
        t = 0
        for e in episodes:
            n = int(episode_len[e])
            step[t : t + n, k] = np.arange(episode_start[e], episode_start[e] + n)
            valid[t : t + n, k] = True
            start[t + 1 : t + n, k] = False
            t += n
    return StreamLayout(step, valid, start)
