"""How much of a segmenter's lower mIoU at 640x480 is the camera's view, not the squeeze: each
segmenter on the 128x128 validation frames of `xgx segmenter eval`'s default, scored on all of
each frame and on its central 96 rows only. Those rows are the 640x480 camera's field of view
at the training pixel scale (HFOV 79 degrees: fx = 77.7 px at 128 wide, and 2 atan(48 / 77.7) =
63.4 degrees, the 640x480 camera's vertical field; the poses are those of the 640x480 frames
of the same sampler). Scored twice: with the network seeing the full frame (the context above
and below that the 640x480 camera does not see), and seeing only those rows (a 128x96 input,
the training pixel scale, the aspect kept), as a camera of that field of view would show it.

    .venv/bin/python benchmarks/segmenter_crop_check.py SEGMENTER.pt [...] > OUT.json

Prints JSON: per segmenter, mIoU and per-category IoU on the full frames and on the central
rows, seen both ways; the frames' config. One torch thread; ~1 min per segmenter.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np
import torch

from xgx.envs.objectnav.frames import load_or_render
from xgx.eval.segmenter import eval_frames_default
from xgx.perception.labels import CLASS_NAMES, NUM_CLASSES, to_class
from xgx.perception.scores import confusion_matrix, json_safe, scores
from xgx.perception.segmenter import LearnedSegmenter
from xgx.utils.hashing import file_sha256

ROWS_4X3 = slice(16, 112)
"""the central 96 of 128 rows: the 640x480 camera's vertical field at 128 px across"""


def scored(confusion: np.ndarray) -> dict[str, Any]:
    s = scores(confusion)
    iou = {n: round(s["per_class"][n]["iou"], 4) for n in CLASS_NAMES[1:]}
    return {"miou": round(s["miou"], 4), "iou": iou}


def check(path: str, batch: int = 32) -> dict[str, Any]:
    seg = LearnedSegmenter.from_checkpoint(path)
    cfg = eval_frames_default()
    frames = load_or_render(cfg, progress=False)
    full = np.zeros((NUM_CLASSES, NUM_CLASSES), np.int64)
    central, alone = np.zeros_like(full), np.zeros_like(full)
    for k in range(0, len(frames), batch):
        part = frames.subset(slice(k, k + batch))
        depth = part.depth_m.astype(np.float32)
        pred = to_class(seg.predict_batch(part.rgb, depth))
        target = to_class(part.semantic)
        full += confusion_matrix(target, pred)
        central += confusion_matrix(target[:, ROWS_4X3], pred[:, ROWS_4X3])
        seg.input_hw = (96, 128)  # the rows alone, at their own size (the network is convolutional)
        rgb_rows = np.ascontiguousarray(part.rgb[:, ROWS_4X3])
        rows_pred = seg.predict_batch(rgb_rows, np.ascontiguousarray(depth[:, ROWS_4X3]))
        seg.input_hw = (128, 128)
        alone += confusion_matrix(target[:, ROWS_4X3], to_class(rows_pred))
    return {
        "segmenter": path,
        "sha256": file_sha256(path),
        "frames": {
            "split": cfg.split,
            "houses": cfg.houses,
            "per_house": cfg.frames_per_house,
            "size": f"{cfg.width}x{cfg.height}",
            "seed": cfg.seed,
            "count": len(frames),
        },
        "full_frame": scored(full),
        "central_rows_4x3_seen_in_the_full_frame": scored(central),
        "central_rows_4x3_seen_alone": scored(alone),
    }


def main(paths: list[str]) -> dict[str, Any]:
    torch.set_num_threads(1)
    return {
        "command": "python benchmarks/segmenter_crop_check.py " + " ".join(paths),
        "rows": "central 96 of 128 (16..111): the 640x480 camera's vertical field",
        "segmenters": [check(p) for p in paths],
    }


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print(json.dumps(json_safe(main(sys.argv[1:])), indent=1))
