"""Label mapping between the renderer's per-pixel ids and the segmentation network's classes.

The renderer (and the environment's `semantic` observation, DESIGN section 2) gives every pixel
an ObjectNav category id 0..5 in HM3D order (`CATEGORIES`: chair, bed, plant, toilet, tv_monitor,
sofa) or -1 for anything else. The network predicts `NUM_CLASSES` = 7 classes: class 0 is
"other" and class k + 1 is category k, so cross-entropy targets are never negative. Both
functions take integer arrays of any shape.
"""

from __future__ import annotations

import numpy as np

from xgx.task.spec import CATEGORIES

OTHER = -1
"""category id of every pixel that is not an ObjectNav category"""
CLASS_NAMES: tuple[str, ...] = ("other", *CATEGORIES)
"""network class k is named CLASS_NAMES[k]"""
NUM_CLASSES = len(CLASS_NAMES)


def to_class(semantic: np.ndarray) -> np.ndarray:
    """Category ids (-1..5) -> network classes (0..6), int64; raises on any other id."""
    s = np.asarray(semantic)
    if s.size and (int(s.min()) < OTHER or int(s.max()) >= len(CATEGORIES)):
        raise ValueError(
            f"category ids must lie in [-1, {len(CATEGORIES) - 1}], got [{s.min()}, {s.max()}]"
        )
    return s.astype(np.int64) + 1


def to_category(classes: np.ndarray) -> np.ndarray:
    """Network classes (0..6) -> category ids (-1..5), int32 (the `semantic` convention)."""
    c = np.asarray(classes)
    if c.size and (int(c.min()) < 0 or int(c.max()) >= NUM_CLASSES):
        raise ValueError(f"classes must lie in [0, {NUM_CLASSES - 1}], got [{c.min()}, {c.max()}]")
    return c.astype(np.int32) - 1
