"""Segmentation scores from a confusion matrix: per-class IoU, precision, recall.

`confusion[t, p]` counts pixels of true class t predicted as class p (network classes, see
`labels`: 0 other, k + 1 category k). For a class c: IoU = TP / (TP + FP + FN), precision =
TP / (TP + FP), recall = TP / (TP + FN), NaN where the denominator is 0 (reported as null).
mIoU averages the six ObjectNav categories only ("other" is most of every frame and would
flatter the mean), over those present in the ground truth.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from xgx.perception.labels import CLASS_NAMES, NUM_CLASSES, to_class


def confusion_matrix(target: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """int64 (NUM_CLASSES, NUM_CLASSES) from class arrays of the same shape."""
    t, p = np.asarray(target).ravel(), np.asarray(pred).ravel()
    if t.shape != p.shape:
        raise ValueError(f"target {t.shape} and prediction {p.shape} differ")
    return np.bincount(t * NUM_CLASSES + p, minlength=NUM_CLASSES**2).reshape(
        NUM_CLASSES, NUM_CLASSES
    )


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.nan


def scores(confusion: np.ndarray) -> dict[str, Any]:
    """Per-class `iou`, `precision`, `recall`, pixel counts; `miou` over the categories."""
    cm = np.asarray(confusion, np.float64)
    tp = np.diag(cm)
    gt, pr = cm.sum(axis=1), cm.sum(axis=0)
    per_class = {}
    for c, name in enumerate(CLASS_NAMES):
        per_class[name] = {
            "iou": _ratio(tp[c], gt[c] + pr[c] - tp[c]),
            "precision": _ratio(tp[c], pr[c]),
            "recall": _ratio(tp[c], gt[c]),
            "gt_pixels": int(gt[c]),
            "pred_pixels": int(pr[c]),
        }
    present = [per_class[n]["iou"] for n in CLASS_NAMES[1:] if per_class[n]["gt_pixels"] > 0]
    return {
        "per_class": per_class,
        "miou": float(np.mean(present)) if present else math.nan,
        "pixel_accuracy": _ratio(float(tp.sum()), float(cm.sum())),
    }


def json_safe(value: Any) -> Any:
    """NaN -> None, recursively (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


class LabelledFrames(Protocol):
    """Rendered frames with their labels (`xgx.envs.objectnav.frames.Frames`)."""

    rgb: np.ndarray
    depth_m: np.ndarray
    semantic: np.ndarray

    def __len__(self) -> int: ...

    def subset(self, index: slice) -> LabelledFrames: ...


class BatchSegmenter(Protocol):
    def predict_batch(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray: ...


def evaluate_frames(
    segmenter: BatchSegmenter, frames: LabelledFrames, batch_size: int = 32
) -> dict[str, Any]:
    """Scores (`scores.scores`) of `segmenter` on `frames`, with its confidence threshold."""
    cm = np.zeros((NUM_CLASSES, NUM_CLASSES), np.int64)
    for k in range(0, len(frames), batch_size):
        part = frames.subset(slice(k, k + batch_size))
        pred = segmenter.predict_batch(part.rgb, part.depth_m.astype(np.float32))
        cm += confusion_matrix(to_class(part.semantic), to_class(pred))
    out = scores(cm)
    out["confusion"] = cm.tolist()
    return out
