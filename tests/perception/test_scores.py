"""Confusion matrix and IoU / precision / recall against hand-computed values."""

from __future__ import annotations

import math

import numpy as np

from xgx.perception.scores import confusion_matrix, json_safe, scores


def test_scores_by_hand() -> None:
    # classes: 0 other, 1 chair, 2 bed; 10 pixels
    target = np.array([0, 0, 0, 0, 1, 1, 1, 1, 2, 2])
    pred = np.array([0, 0, 0, 1, 1, 1, 1, 0, 2, 1])
    cm = confusion_matrix(target, pred)
    assert cm[1, 1] == 3 and cm[0, 1] == 1 and cm[1, 0] == 1 and cm[2, 1] == 1
    s = scores(cm)
    chair = s["per_class"]["chair"]
    assert math.isclose(chair["iou"], 3 / (3 + 2 + 1))  # TP 3, FP 2 (other, bed), FN 1
    assert math.isclose(chair["precision"], 3 / 5) and math.isclose(chair["recall"], 3 / 4)
    bed = s["per_class"]["bed"]
    assert math.isclose(bed["iou"], 1 / 2) and math.isclose(bed["precision"], 1.0)
    assert math.isnan(s["per_class"]["sofa"]["iou"])  # absent everywhere
    assert math.isclose(s["miou"], (0.5 + 0.5) / 2)  # chair and bed only: present categories
    assert math.isclose(s["pixel_accuracy"], 7 / 10)
    assert json_safe(s)["per_class"]["sofa"]["iou"] is None
