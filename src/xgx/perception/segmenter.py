"""The `Segmenter` interface of f_semantic, the ground-truth pass-through and the learned one.

A segmenter maps one egocentric frame to a per-pixel ObjectNav category:
`predict(rgb, depth) -> int32 (H, W)`, category ids 0..5 (`CATEGORIES` order) and -1 for
anything else, where `rgb` is uint8 (H, W, 3) and `depth` float32 metres, (H, W, 1) or (H, W),
0 = invalid (DESIGN section 2). That is all the phase switch and the exploit module see
(`CompositeAgent(..., segmenter=...)`), so any object with this method plugs in: the simulator's
labels (`GroundTruthSegmenter`, the paper's upper bound, Table 2 row 4), the RGB-D network trained
here (`LearnedSegmenter`), or an external detector (`xgx.perception.external`).

Calibration: a learned segmenter's checkpoint may record a temperature and class biases for its
logits (`xgx.perception.calibration`, fitted by `xgx segmenter calibrate`); every probability
it gives, labels and goal evidence alike, is then the calibrated one.

Operating point: a learned segmenter's checkpoint may record the settings an agent runs it with
(`operating_point`: the labels' `threshold` and `min_component_pixels`, the goal evidence's
`goal_evidence`, `confirm_frames`, `confirm_probability` and `verify_steps`, the exploit module's
`goal_erode_px` (how far inside the mask goal pixels must lie), and where they were chosen:
`chosen_on`, `criterion`, `command`, the measured `success` and `spl`), written into the file
by `write_operating_point` (the weights untouched) and read by `read_operating_point`; chosen
by `benchmarks/segmenter_operating_point.py`. A setting given explicitly always wins
(`operating_setting`); a checkpoint without one runs as before any was recorded: threshold 0.5,
no region filter (`LABEL_DEFAULTS`), the goal evidence's and the exploit module's own defaults.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import scipy.ndimage
import torch
import torch.nn.functional as F

from xgx.perception.calibration import Calibration, recorded_calibration
from xgx.perception.interface import Segmenter as Segmenter  # re-exported
from xgx.perception.labels import OTHER, to_category, to_class
from xgx.perception.model import ModelConfig, RedNetLite
from xgx.utils.checkpoint import CheckpointError, read_checkpoint
from xgx.utils.device import resolve_device
from xgx.utils.onnx import OnnxSession
from xgx.utils.runs import write_atomic

LABEL_DEFAULTS: dict[str, Any] = {"threshold": 0.5, "min_component_pixels": 0}
"""the label settings of a checkpoint without an operating point (those before one existed)"""

OPERATING_POINT_SETTINGS = (
    "threshold",
    "min_component_pixels",
    "goal_evidence",
    "confirm_frames",
    "confirm_probability",
    "verify_steps",
    "goal_erode_px",
)
"""the settings an operating point fixes: the labels' (`LearnedSegmenter`), the goal evidence's
(`xgx.exploit.evidence.EvidenceConfig`, fields of the same names: `verify_steps` is the nearer
look at an unconfirmed candidate, `xgx.agents.composite.CompositeAgent`) and the exploit module's
`goal_erode_px` (`xgx.exploit.module.ExploitConfig`: a learned mask's outline may lie on the
background, which pulls the goal's box towards the agent and its STOP short). The two pixel
counts, `min_component_pixels` and `goal_erode_px`, count the segmenter's own pixels (its
training resolution), so a point means the same at any camera: the agent scales the erosion to
its frames (`xgx.agents.policy_agent.with_frame_erosion`)."""

ERODE_BEFORE_RECORDED = 0
"""`goal_erode_px` of a point recorded before the setting was part of it (what ran then)"""

VERIFY_BEFORE_RECORDED = 0
"""`verify_steps` of a point recorded before the setting was part of it (no nearer look)"""

OPERATING_POINT_PROVENANCE = ("chosen_on", "criterion", "command", "success", "spl")
"""what every recorded operating point says about where it comes from"""


class GroundTruthSegmenter:
    """The simulator's labels through the `Segmenter` interface (the upper bound).

    Reads the environment's renderer at its current pose, so it needs no access to the
    observation dict; it checks that `rgb` is the frame at that pose (a stale or foreign frame
    would silently give wrong labels). Its labels are certain (`label_confidence`): the goal
    evidence passes them through as they are.
    """

    label_confidence = 1.0

    def __init__(self, env: Any) -> None:
        self.env = env.unwrapped

    def predict(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        p = self.env.pose
        frame = self.env.renderer.render(p.x_m, p.y_m, p.yaw_rad, p.tilt_rad)
        if frame.rgb.shape != rgb.shape or not np.array_equal(frame.rgb, rgb):
            raise RuntimeError("GroundTruthSegmenter: rgb is not the environment's current frame")
        return np.asarray(frame.semantic, np.int32)


def to_tensors(rgb: np.ndarray, depth: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """uint8 (B, H, W, 3) or (H, W, 3) and metres (B, H, W[, 1]) or (H, W[, 1]) ->
    float (B, 3, H, W) and (B, 1, H, W); NaN depth becomes 0 (invalid)."""
    rgb_a, depth_a = np.asarray(rgb), np.asarray(depth, np.float32)
    if rgb_a.ndim == 3:
        rgb_a, depth_a = rgb_a[None], depth_a[None]
    if depth_a.ndim == 4:
        depth_a = depth_a[..., 0]
    if rgb_a.ndim != 4 or rgb_a.shape[-1] != 3 or depth_a.shape != rgb_a.shape[:3]:
        raise ValueError(f"rgb {np.shape(rgb)} and depth {np.shape(depth)} do not match")
    rgb_t = torch.as_tensor(rgb_a, dtype=torch.float32).permute(0, 3, 1, 2).contiguous()
    depth_t = torch.nan_to_num(torch.as_tensor(depth_a, dtype=torch.float32)[:, None], nan=0.0)
    return rgb_t, depth_t


def to_network_input(
    rgb: torch.Tensor, depth_m: torch.Tensor, hw: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, 3, H, W) RGB and (B, 1, H, W) depth resized to the network's input `hw`: RGB
    bilinear, depth nearest (an average of depths across an edge is a surface that is not
    there). The one resize of a frame from another camera, at inference and in training
    (`xgx.train.segmenter.to_network_frames`)."""
    rgb = F.interpolate(rgb, hw, mode="bilinear", align_corners=False)
    return rgb, F.interpolate(depth_m, hw, mode="nearest")


def drop_small_components(semantic: np.ndarray, min_pixels: int) -> np.ndarray:
    """Category ids (H, W) with every 8-connected region of one category smaller than
    `min_pixels` set to -1 (speckle of a learned mask: a few goal pixels near the agent are
    enough for the exploit module to STOP)."""
    out = np.array(semantic, np.int32, copy=True)
    if min_pixels <= 1:
        return out
    for c in np.unique(out[out >= 0]):
        regions, n = scipy.ndimage.label(out == c, structure=np.ones((3, 3), bool))
        sizes = np.bincount(regions.ravel(), minlength=n + 1)
        small = sizes < min_pixels
        small[0] = False  # background of this category's labelling
        out[small[regions]] = OTHER
    return out


Runtime = Literal["eager", "torchscript", "onnxruntime"]
RUNTIMES: tuple[Runtime, ...] = ("eager", "torchscript", "onnxruntime")
"""how a learned segmenter's network runs on CPU (`LearnedSegmenter`)"""

DEFAULT_RUNTIME: Runtime = "onnxruntime"
"""the runtime of a segmenter loaded from a checkpoint unless one is asked for: the fastest on
CPU, and it gave the same record for every episode as `torchscript` (the default before it) on
the evaluations checked (docs/perception.md, "The network")"""


def check_runtime(runtime: str) -> Runtime:
    """`runtime` if it is one of `RUNTIMES`, else ValueError (one line)."""
    if runtime not in RUNTIMES:
        raise ValueError(f"segmenter runtime must be one of {', '.join(RUNTIMES)}; got {runtime!r}")
    return runtime


def torchscript_trace(model: RedNetLite, rgb: torch.Tensor, depth_m: torch.Tensor) -> Any:
    """`model` frozen as a TorchScript trace for the shapes of `rgb` and `depth_m`."""
    with torch.no_grad(), warnings.catch_warnings():
        # the shape checks of `forward` hold for this shape: the trace may fix them
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        # torch 2.13 warns that jit is deprecated; torch.export's module, measured beside it,
        # gains nothing over the eager network
        warnings.simplefilter("ignore", DeprecationWarning)
        return torch.jit.freeze(torch.jit.trace(model, (rgb, depth_m)).eval())


class OnnxNetwork:
    """`model` exported to ONNX for the shapes of `rgb` and `depth_m` (in memory) and run by an
    ONNX Runtime session on one thread (`xgx.utils.onnx.OnnxSession`): called like the model,
    on CPU tensors, it returns the logits as a tensor."""

    def __init__(self, model: RedNetLite, rgb: torch.Tensor, depth_m: torch.Tensor) -> None:
        self.session = OnnxSession(model, (rgb, depth_m), ("rgb", "depth"), ("logits",))

    def __call__(self, rgb: torch.Tensor, depth_m: torch.Tensor) -> torch.Tensor:
        return self.session(rgb, depth_m)[0]


class LearnedSegmenter:
    """RGB-D network -> category ids; pixels whose top probability is below `threshold` are -1,
    and so are regions smaller than `min_component_pixels` (0: keep all). `calibration`
    (`xgx.perception.calibration`; its checkpoint's, None: the raw softmax) shapes every
    probability: the labels' and the goal evidence's.

    Frames of another resolution are resized to the training resolution (bilinear for RGB,
    nearest for depth) and the labels and probabilities are resized back (nearest); the labels'
    `min_component_pixels` counts the network's pixels, as an operating point's `goal_erode_px`
    does (`xgx.agents.policy_agent.with_frame_erosion`). `operating_point`: the one its
    checkpoint records (None: none, or not loaded from a checkpoint).

    `runtime` (`RUNTIMES`), how the network runs on CPU (on CUDA always eager):
    - `eager`: the PyTorch module as it is (the default of a segmenter around a network in
      training: the others keep the weights they were made with);
    - `torchscript`: a frozen TorchScript trace, one per input shape, made on first use: the
      same numbers bit for bit (tested) and about a quarter less time per 128x128 frame on one
      core, where Python's per-module overhead is much of it;
    - `onnxruntime` (what `from_checkpoint` sets by default, `DEFAULT_RUNTIME`): the network
      exported to ONNX (in memory, one per input shape, on first use) and run by ONNX Runtime
      on one thread: about 40% less time than `torchscript`
      (`results/objectnav/segmenter_speed.json`), logits within about 1e-5 of the eager ones
      rather than bit for bit (tested against them).
    `frozen=True` is the older spelling of `runtime="torchscript"`.
    """

    def __init__(
        self,
        model: RedNetLite,
        input_hw: tuple[int, int],
        threshold: float = 0.5,
        source: str = "",
        min_component_pixels: int = 0,
        operating_point: dict[str, Any] | None = None,
        calibration: Calibration | None = None,
        frozen: bool = False,
        runtime: Runtime | None = None,
    ) -> None:
        self.model = model.eval()
        self.runtime: Runtime = check_runtime(
            runtime if runtime is not None else "torchscript" if frozen else "eager"
        )
        self._traces: dict[tuple[int, ...], Any] = {}
        self.input_hw = input_hw
        self.threshold = float(threshold)
        self.source = source
        self.min_component_pixels = int(min_component_pixels)
        self.operating_point = operating_point
        self.calibration = calibration

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        threshold: float | None = None,
        min_component_pixels: int | None = None,
        device: str = "cpu",
        runtime: Runtime | None = None,
    ) -> LearnedSegmenter:
        """The segmenter of checkpoint `path`, its network on `device` (auto, cpu or cuda) run
        by `runtime` (None: `DEFAULT_RUNTIME`); `threshold` and `min_component_pixels` None: the
        checkpoint's operating point, else `LABEL_DEFAULTS`."""
        ckpt = load_checkpoint(path)
        point = recorded_operating_point(ckpt, path)
        model = RedNetLite(model_config(ckpt["config"]))
        model.load_state_dict(ckpt["model"])
        model.to(resolve_device(device))
        hw = (int(ckpt["config"]["frames"]["height"]), int(ckpt["config"]["frames"]["width"]))
        t, _ = operating_setting(point, "threshold", threshold, LABEL_DEFAULTS["threshold"])
        m, _ = operating_setting(
            point,
            "min_component_pixels",
            min_component_pixels,
            LABEL_DEFAULTS["min_component_pixels"],
        )
        calibration = recorded_calibration(ckpt, path)
        run = DEFAULT_RUNTIME if runtime is None else runtime
        return cls(model, hw, t, str(path), m, point, calibration, runtime=run)

    @property
    def frozen(self) -> bool:
        """Whether the network runs other than eagerly on CPU (`runtime`)."""
        return self.runtime != "eager"

    @torch.no_grad()
    def probabilities(
        self, rgb: np.ndarray, depth: np.ndarray, classes: list[int] | None = None
    ) -> torch.Tensor:
        """Softmax over classes, (B, NUM_CLASSES, H, W) at the input's resolution; with
        `classes`, only those channels (B, len(classes), H, W), the same numbers: they are
        picked before the nearest-neighbour resize to the input's resolution, which at 640x480
        is most of the time of resizing every class."""
        probs, hw = self._network_probabilities(rgb, depth, classes)
        if hw != self.input_hw:
            probs = F.interpolate(probs, hw, mode="nearest")
        return probs

    @torch.no_grad()
    def _network_probabilities(
        self, rgb: np.ndarray, depth: np.ndarray, classes: list[int] | None = None
    ) -> tuple[torch.Tensor, tuple[int, int]]:
        """The softmax at the network's resolution (`input_hw`), and the input's (H, W)."""
        device = next(self.model.parameters()).device
        rgb_t, depth_t = (t.to(device) for t in to_tensors(rgb, depth))
        hw = (int(rgb_t.shape[-2]), int(rgb_t.shape[-1]))
        if hw != self.input_hw:
            rgb_t, depth_t = to_network_input(rgb_t, depth_t, self.input_hw)
        logits = self.network(rgb_t, depth_t)
        if self.calibration is not None:
            logits = self.calibration.apply(logits)
        probs = torch.softmax(logits, dim=1)
        return (probs if classes is None else probs[:, classes]), hw

    def network(self, rgb: torch.Tensor, depth_m: torch.Tensor) -> torch.Tensor:
        """The network's logits (`RedNetLite.forward`); on CPU through this input shape's
        trace or ONNX Runtime session as `runtime` says (made on first use)."""
        if self.runtime == "eager" or rgb.device.type != "cpu":
            return self.model(rgb, depth_m)
        key = tuple(rgb.shape)
        compiled = self._traces.get(key)
        if compiled is None:
            make = torchscript_trace if self.runtime == "torchscript" else OnnxNetwork
            compiled = self._traces[key] = make(self.model, rgb, depth_m)
        logits: torch.Tensor = compiled(rgb, depth_m)
        return logits

    def goal_probability(self, rgb: np.ndarray, depth: np.ndarray, goal: int) -> np.ndarray:
        """float32 (H, W): the probability of category `goal` at each pixel of one frame (the
        goal evidence's input; `threshold` and `min_component_pixels` shape the labels only)."""
        k = int(to_class(np.asarray(goal)))  # the network's class of category `goal`
        return self.probabilities(rgb, depth, [k])[0, 0].cpu().numpy().astype(np.float32)

    def predict_batch(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """int32 (B, H, W) category ids for a batch of frames. The labels are made at the
        network's resolution (`input_hw`), then resized to the frames' (nearest): the top class
        and the threshold give the same labels either way (a nearest resize only repeats
        pixels), and `min_component_pixels` counts the network's pixels, so an operating point
        means the same at any camera."""
        probs, hw = self._network_probabilities(rgb, depth)
        top, classes = probs.max(dim=1)
        out = to_category(classes.cpu().numpy())
        out[top.cpu().numpy() < self.threshold] = OTHER
        if self.min_component_pixels > 1:
            out = np.stack([drop_small_components(m, self.min_component_pixels) for m in out])
        if hw != self.input_hw:
            ids = torch.from_numpy(out).to(torch.float32)[:, None]  # ids -1..5: exact in float
            out = F.interpolate(ids, hw, mode="nearest")[:, 0].numpy().astype(np.int32)
        return out

    def predict(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        return self.predict_batch(rgb, depth)[0]


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """A segmenter checkpoint; `CheckpointError` (one line) if unreadable or not one."""
    return read_checkpoint(Path(path), {"model", "config"})


def model_config(config: dict[str, Any]) -> ModelConfig:
    m = config["model"]
    widths = tuple(int(w) for w in m["widths"])
    # checkpoints from before these were choices have residual blocks throughout
    return ModelConfig(
        widths=widths,
        groups=int(m["groups"]),
        stem=m.get("stem", "block"),
        depth_stages=m.get("depth_stages", "block"),
    )


def export_model(checkpoint: str | Path, out: str | Path) -> Path:
    """A training checkpoint without optimiser and RNG state (a third of the size): what
    `LearnedSegmenter.from_checkpoint` needs, for committing next to the results."""
    ckpt = load_checkpoint(checkpoint)
    keep = ("version", "checkpoint_version", "generator_version", "config", "model", "step")
    # a calibration and an operating point belong to these weights: kept from a file that has
    # them (an export of a training checkpoint has neither until `write_calibration` and
    # `write_operating_point`)
    slim = {k: ckpt[k] for k in (*keep, "calibration", "operating_point") if k in ckpt}
    slim["train_seconds"] = ckpt.get("train_seconds", float("nan"))
    slim["exported_from"] = str(checkpoint)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(slim, out)
    return out


def check_operating_point(
    point: Mapping[str, Any], where: str = "operating point"
) -> dict[str, Any]:
    """`point` as a plain dict; ValueError naming `where` and the problem unless it holds every
    setting (`OPERATING_POINT_SETTINGS`, each of its type and range) and its provenance
    (`OPERATING_POINT_PROVENANCE`)."""
    missing = [
        k for k in (*OPERATING_POINT_SETTINGS, *OPERATING_POINT_PROVENANCE) if k not in point
    ]
    if missing:
        raise ValueError(f"{where} lacks {missing}")

    def number(key: str, kind: type) -> float:
        value = point[key]
        ok = isinstance(value, int | float) if kind is float else isinstance(value, int)
        if not ok or isinstance(value, bool):
            raise ValueError(f"{where}: {key} must be a {kind.__name__}, got {value!r}")
        return float(value)

    problems = []
    if not 0.0 <= number("threshold", float) <= 1.0:
        problems.append("threshold must lie in [0, 1]")
    if number("min_component_pixels", int) < 0:
        problems.append("min_component_pixels must be >= 0")
    if number("goal_erode_px", int) < 0:
        problems.append("goal_erode_px must be >= 0")
    if number("verify_steps", int) < 0:
        problems.append("verify_steps must be >= 0")
    if number("confirm_frames", int) < 1:
        problems.append("confirm_frames must be >= 1")
    if not 0.0 < number("confirm_probability", float) < 1.0:
        problems.append("confirm_probability must lie in (0, 1)")
    if not isinstance(point["goal_evidence"], bool):
        problems.append("goal_evidence must be true or false")
    if problems:
        got = {k: point[k] for k in OPERATING_POINT_SETTINGS}
        raise ValueError(f"{where}: {'; '.join(problems)}; got {got}")
    return dict(point)


def recorded_operating_point(ckpt: Mapping[str, Any], path: str | Path) -> dict[str, Any] | None:
    """The operating point of loaded checkpoint `ckpt` (from file `path`), None without one;
    `CheckpointError` (one line) if it is malformed."""
    point = ckpt.get("operating_point")
    if point is None:
        return None
    if not isinstance(point, Mapping):
        raise CheckpointError(f"checkpoint {path}: operating_point is a {type(point).__name__}")
    if "goal_erode_px" not in point:  # recorded before the setting was part of a point
        point = {**point, "goal_erode_px": ERODE_BEFORE_RECORDED}
    if "verify_steps" not in point:  # likewise
        point = {**point, "verify_steps": VERIFY_BEFORE_RECORDED}
    try:
        return check_operating_point(point, f"checkpoint {path}: operating point")
    except ValueError as exc:
        raise CheckpointError(str(exc)) from None


def read_operating_point(path: str | Path) -> dict[str, Any] | None:
    """The operating point recorded in segmenter checkpoint `path` (`write_operating_point`);
    None for a checkpoint without one."""
    return recorded_operating_point(load_checkpoint(path), path)


def write_operating_point(path: str | Path, point: Mapping[str, Any]) -> Path:
    """Record `point` (`check_operating_point`) as the `operating_point` of segmenter checkpoint
    `path`, replacing any recorded before; every other entry, the weights included, is written
    back as it was loaded. Atomic: a temporary file in the same folder, then a rename."""
    path = Path(path)
    state = load_checkpoint(path)
    state["operating_point"] = check_operating_point(point)
    buf = io.BytesIO()
    torch.save(state, buf)
    return write_atomic(path, buf.getvalue())


def operating_setting(
    point: Mapping[str, Any] | None, key: str, given: Any, default: Any
) -> tuple[Any, str]:
    """One setting of the operating point and where it comes from: `given` unless None
    ('option': an explicit value always wins), else the recorded `point`'s ('checkpoint'),
    else `default` ('default')."""
    if given is not None:
        return given, "option"
    if point is not None and key in point:
        return point[key], "checkpoint"
    return default, "default"
