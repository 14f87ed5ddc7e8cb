"""The `Segmenter` interface (f_semantic), free of torch so that any layer can name it.

`predict(rgb, depth) -> int (H, W)`: ObjectNav category id per pixel (0..5), -1 for anything
else. `rgb` uint8 (H, W, 3); `depth` float32 (H, W, 1) metres.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Segmenter(Protocol):
    def predict(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray: ...
