"""The plug-in point for an external detector (Detic, Mask R-CNN, ...) as a `Segmenter`.

Anything with `predict(rgb, depth) -> int32 (H, W)` category ids (-1 other) is a segmenter; the
phase switch and the exploit module see nothing else. For an instance-segmentation detector,
write one function `detect(rgb) -> list[Detection]` (label in the detector's vocabulary, score,
boolean mask) and wrap it::

    from xgx.perception.external import DetectorSegmenter

    def detect(rgb):                       # e.g. a Detic / Mask R-CNN predictor
        out = predictor(rgb[..., ::-1])    # many detectors expect BGR
        inst = out["instances"]
        return [Detection(names[c], float(s), m.numpy())
                for c, s, m in zip(inst.pred_classes, inst.scores, inst.pred_masks)]

    segmenter = DetectorSegmenter(detect, label_map=COCO_TO_OBJECTNAV, threshold=0.5)

and expose a zero-argument factory `my_module:make_segmenter` returning it. `load_segmenter`
accepts either a checkpoint of the learned segmenter (`*.pt`) or such a `module:factory`, and so
does the `exploit_lastmile_learned` agent (`--agent-option segmenter=my_module:make_segmenter`).
No code of xgx needs to change. Such a segmenter has no checkpoint, so no recorded operating
point (`xgx.perception.segmenter`): the agents run the goal evidence at its defaults unless
given (`--agent-option confirm_frames=3 confirm_probability=0.95`), and its factory sets its
own threshold.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from xgx.perception.labels import OTHER
from xgx.perception.segmenter import LearnedSegmenter, Segmenter, check_runtime
from xgx.task.spec import CATEGORY_ID

COCO_TO_OBJECTNAV: dict[str, str] = {
    "chair": "chair",
    "couch": "sofa",
    "potted plant": "plant",
    "bed": "bed",
    "toilet": "toilet",
    "tv": "tv_monitor",
}
"""COCO class names (Mask R-CNN's vocabulary) of the six ObjectNav categories."""


@dataclass(frozen=True)
class Detection:
    """One instance: `label` in the detector's vocabulary, `score` in [0, 1], `mask` bool (H, W)."""

    label: str
    score: float
    mask: np.ndarray


class DetectorSegmenter:
    """An instance detector as a `Segmenter`: detections mapped to categories, painted by score.

    Detections below `threshold` or whose label is not in `label_map` are dropped; where masks
    overlap, the higher score wins. `depth` is ignored (the interface allows RGB-only models).
    """

    def __init__(
        self,
        detect: Callable[[np.ndarray], list[Detection]],
        label_map: Mapping[str, str] | None = None,
        threshold: float = 0.5,
    ) -> None:
        self.detect = detect
        self.label_map = dict(COCO_TO_OBJECTNAV if label_map is None else label_map)
        unknown = set(self.label_map.values()) - set(CATEGORY_ID)
        if unknown:
            raise ValueError(f"label_map targets unknown categories {sorted(unknown)}")
        self.threshold = float(threshold)

    def predict(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        out = np.full(rgb.shape[:2], OTHER, np.int32)
        kept = [
            d for d in self.detect(rgb) if d.score >= self.threshold and d.label in self.label_map
        ]
        for d in sorted(kept, key=lambda d: d.score):  # ascending: the best is painted last
            mask = np.asarray(d.mask, bool)
            if mask.shape != out.shape:
                raise ValueError(
                    f"detection mask {mask.shape} does not match the image {out.shape}"
                )
            out[mask] = CATEGORY_ID[self.label_map[d.label]]
        return out


def load_segmenter(
    spec: str,
    threshold: float | None = None,
    min_component_pixels: int | None = None,
    runtime: str | None = None,
    **kwargs: Any,
) -> Segmenter:
    """A learned-segmenter checkpoint (`path.pt`, with its `threshold` and
    `min_component_pixels`; None: the checkpoint's operating point, else 0.5 and 0; its network
    run by `runtime`, None: the default, `xgx.perception.segmenter.RUNTIMES`;
    `LearnedSegmenter.from_checkpoint`) or a factory `module:function(**kwargs)` (which has no
    checkpoint: the three do not apply to it, and a `runtime` given is an error)."""
    if spec.endswith(".pt"):
        run = None if runtime is None else check_runtime(runtime)
        return LearnedSegmenter.from_checkpoint(spec, threshold, min_component_pixels, runtime=run)
    module, sep, attr = spec.partition(":")
    if not sep:
        raise ValueError(f"segmenter {spec!r} is neither a .pt checkpoint nor module:factory")
    if runtime is not None:
        raise ValueError(
            f"segmenter {spec}: a runtime ({runtime}) applies to a .pt checkpoint only"
        )
    made: Segmenter = getattr(importlib.import_module(module), attr)(**kwargs)
    if not callable(getattr(made, "predict", None)):
        raise TypeError(f"{spec} returned {type(made).__name__}, which has no predict(rgb, depth)")
    return made
