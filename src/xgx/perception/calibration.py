"""Post-hoc calibration of the segmenter's class probabilities: a temperature and one bias per
class on the network's logits, fitted by negative log-likelihood on labelled frames the network
did not train on, and recorded in its checkpoint.

    probabilities = softmax(logits / temperature + class_bias),   class_bias[0] = 0

(class 0 is "other"; softmax is unchanged by a shift common to all classes, so fixing one bias
makes the fit unique). Logits are (B, NUM_CLASSES, H, W) or (N, NUM_CLASSES).

Why: the network trains with median-frequency class weights (`xgx.train.segmenter`), under
which cross-entropy's minimiser is each class's probability times its weight, renormalised:
every object class is inflated against "other" by roughly its weight. It predicts objects too
often (chair: precision 0.63 at recall 0.76 on val frames) and too confidently (object pixels'
calibration error 0.133). A bias near -log(weight) undoes the first (logit adjustment, Menon et
al., ICLR 2021), a temperature the second (Guo et al., ICML 2017). Both change what the goal
evidence integrates and the labels (top class, threshold), so an operating point chosen before
belongs to other probabilities: `write_calibration` drops it.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F

from xgx.perception.labels import NUM_CLASSES
from xgx.utils.checkpoint import CheckpointError, read_checkpoint
from xgx.utils.runs import write_atomic


@dataclass(frozen=True)
class Calibration:
    """`temperature` > 0 and `class_bias` (NUM_CLASSES floats, the first 0)."""

    temperature: float
    class_bias: tuple[float, ...]

    def __post_init__(self) -> None:
        t, b = self.temperature, self.class_bias
        if not (math.isfinite(t) and t > 0):
            raise ValueError(f"calibration: temperature must be a positive number, got {t!r}")
        if len(b) != NUM_CLASSES or not all(math.isfinite(v) for v in b):
            raise ValueError(f"calibration: class_bias must be {NUM_CLASSES} numbers, got {b!r}")
        if b[0] != 0.0:
            raise ValueError(f"calibration: class_bias[0] (other) must be 0, got {b[0]!r}")

    def apply(self, logits: torch.Tensor) -> torch.Tensor:
        """Calibrated logits (the class axis is 1), same shape and dtype."""
        shape = [1] * logits.dim()
        shape[1] = NUM_CLASSES
        bias = torch.tensor(self.class_bias, dtype=logits.dtype, device=logits.device)
        return logits / self.temperature + bias.view(shape)

    def to_dict(self) -> dict[str, Any]:
        return {"temperature": self.temperature, "class_bias": list(self.class_bias)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Calibration:
        return cls(float(d["temperature"]), tuple(float(v) for v in d["class_bias"]))


IDENTITY = Calibration(1.0, (0.0,) * NUM_CLASSES)
"""no change: the network's own softmax"""


def nll(logits: torch.Tensor, labels: torch.Tensor, calibration: Calibration = IDENTITY) -> float:
    """Mean negative log-likelihood (nats) of `labels` (N,) under (N, NUM_CLASSES) `logits`."""
    return float(F.cross_entropy(calibration.apply(logits.float()), labels.long()))


def fit(logits: torch.Tensor, labels: torch.Tensor, max_iter: int = 200) -> Calibration:
    """The temperature and biases minimising `nll` on (N, NUM_CLASSES) `logits` and (N,)
    class `labels` (L-BFGS from the identity; the temperature as its logarithm)."""
    x, y = logits.detach().float(), labels.long()
    if x.dim() != 2 or x.shape[1] != NUM_CLASSES or y.shape != x.shape[:1]:
        raise ValueError(f"fit: logits {tuple(x.shape)} and labels {tuple(y.shape)} do not match")
    log_t = torch.zeros(1, requires_grad=True)
    bias = torch.zeros(NUM_CLASSES - 1, requires_grad=True)
    opt = torch.optim.LBFGS([log_t, bias], max_iter=max_iter, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        full = torch.cat([torch.zeros(1), bias])
        loss = F.cross_entropy(x / log_t.exp() + full, y)
        loss.backward()
        return loss

    opt.step(closure)
    return Calibration(float(log_t.detach().exp()), (0.0, *(float(v) for v in bias.detach())))


def recorded_calibration(ckpt: Mapping[str, Any], path: str | Path) -> Calibration | None:
    """The calibration of loaded segmenter checkpoint `ckpt` (from `path`), None without one;
    `CheckpointError` (one line) if it is malformed."""
    entry = ckpt.get("calibration")
    if entry is None:
        return None
    try:
        return Calibration.from_dict(entry)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path}: calibration: {exc}") from None


def write_calibration(
    path: str | Path, calibration: Calibration, provenance: Mapping[str, Any]
) -> bool:
    """Record `calibration` (with `provenance`: where it was fitted, its command) in segmenter
    checkpoint `path`, replacing any before, and drop its operating point (chosen for other
    probabilities); the weights untouched, the write atomic. True if a point was dropped."""
    path = Path(path)
    state = read_checkpoint(path, {"model", "config"})
    state["calibration"] = {**dict(provenance), **calibration.to_dict()}
    dropped = state.pop("operating_point", None) is not None
    buf = io.BytesIO()
    torch.save(state, buf)
    write_atomic(path, buf.getvalue())
    return dropped
