"""The `Segmenter` interface (f_semantic), free of torch so that any layer can name it.

`predict(rgb, depth) -> int (H, W)`: ObjectNav category id per pixel (0..5), -1 for anything
else. `rgb` uint8 (H, W, 3); `depth` float32 (H, W, 1) metres.

Goal confidence, for the goal evidence (`xgx.exploit.evidence`): a segmenter that can give
per-pixel probabilities has `goal_probability(rgb, depth, goal) -> float (H, W)` in [0, 1] (the
learned one does); one that gives only labels is read as confident by its `label_confidence`
attribute, or `LABEL_CONFIDENCE` without one; `label_confidence = 1.0` means its labels are
certain (the ground truth), given as a boolean mask. `goal_confidence` does the dispatch.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

LABEL_CONFIDENCE = 0.7
"""probability that a labels-only segmenter's pixel is the goal where it says goal (and that
it is not, where it says not): provisional, one label is worth logit(0.7) = 0.85 nats of goal
evidence, so the default `EvidenceConfig` confirms a cell after 3 such frames"""


class Segmenter(Protocol):
    def predict(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray: ...


def goal_confidence(
    segmenter: Segmenter, rgb: np.ndarray, depth: np.ndarray, goal: int
) -> np.ndarray:
    """(H, W) goal confidence of category `goal`: float32 probabilities in [0, 1], or a bool
    mask where the segmenter's labels are certain (`label_confidence` 1.0)."""
    probability = getattr(segmenter, "goal_probability", None)
    if probability is not None:
        return np.asarray(probability(rgb, depth, goal), np.float32)
    labels = np.asarray(segmenter.predict(rgb, depth)) == goal
    confidence = float(getattr(segmenter, "label_confidence", LABEL_CONFIDENCE))
    if confidence >= 1.0:
        return labels
    return np.where(labels, confidence, 1.0 - confidence).astype(np.float32)
