"""`xgx serve`: the `Navigator` for a robot computer in another process, over ZeroMQ + msgpack.

One ZeroMQ REP socket (`--bind`, e.g. tcp://0.0.0.0:5555; `tcp://127.0.0.1:*` picks a free
port), one request at a time, each answered with one reply (`xgx.runtime.wire`; docs/runtime.md
has the schema):

- `{"op": "info"}` -> the camera, categories, action names, motion, whether `semantic` is needed;
- `{"op": "reset", "goal": NAME | ID, ["episode_index": K]}` -> `{"episode_index": K}`;
- `{"op": "step", "rgb": A, "depth": A, "pose": [x, y, yaw], "time": T, ["semantic": A]}` ->
  `{"action", "action_name", "phase", "waypoint", "goal_distance_m", "step", "time",
  "compute_s"}` (A: an array map; units and frames as `xgx.runtime.navigator`);
- `{"op": "close"}` -> `{}`, and the server exits.

Every reply has `ok`; `ok: false` comes with `error` (one line) and changes nothing: a malformed
message, an unknown op or field, a frame of the wrong shape or dtype, a NaN pose, an unknown
category. The server keeps serving after any of them (and after an internal error, whose
traceback goes to stderr). The first line on stdout names the endpoint it listens on. With
`--mcap FILE` every answered step is logged there (`xgx.runtime.mcap_log`) after its reply
leaves, so logging adds nothing to the robot's latency.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import tyro
import zmq

from xgx.exploit.module import ExploitRules
from xgx.perception.segmenter import Runtime as SegmenterRuntime
from xgx.policy.runtime import PolicyRuntime
from xgx.runtime.mcap_log import McapLog
from xgx.runtime.navigator import ROBOT_MODULE, Navigator, NavigatorError
from xgx.runtime.wire import PROTOCOL, WireError, decode, encode, unpack_array
from xgx.task.camera import camera_preset
from xgx.task.spec import ACTION_NAMES, CATEGORIES
from xgx.utils.device import Device

FIELDS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "info": (frozenset(), frozenset()),
    "reset": (frozenset({"goal"}), frozenset({"episode_index"})),
    "step": (frozenset({"rgb", "depth", "pose", "time"}), frozenset({"semantic"})),
    "close": (frozenset(), frozenset()),
}
"""per op: (required fields, optional fields) besides `op`"""


@dataclass
class ServeConfig:
    """Serve a shipped XGX agent to a robot over ZeroMQ + msgpack (REQ/REP)."""

    checkpoint: Path = Path("results/objectnav/xgx_cpu.pt")
    """the agent's policy checkpoint (IL, RL or exported)"""
    camera: str = "640x480"
    """the robot camera's preset (xgx.task.camera) or WxH at the paper's HFOV and height"""
    hfov_deg: float | None = None
    """the camera's horizontal field of view in degrees (default: the preset's)"""
    camera_height_m: float | None = None
    """the camera's height above the floor in metres (default: the preset's)"""
    segmenter: str | None = None
    """goal masks from this segmenter (.pt or module:factory); without one, steps send semantic"""
    bind: str = "tcp://127.0.0.1:5555"
    """ZeroMQ endpoint to listen on (tcp://0.0.0.0:PORT for another computer)"""
    seed: int = 0
    """the policy's sampling seed (each episode gets its own stream, xgx.utils.seeding)"""
    deterministic: bool = False
    """take the policy's most likely action instead of sampling"""
    delta_m: float | None = None
    """the phase switch's distance (paper Eq. 2; none: that of the hand-over the checkpoint was
    trained with, `xgx.exploit.handover`: 2.5 m for the paper's)"""
    exploit_rules: ExploitRules = "default"
    """the exploit module's rules (xgx.exploit.module.exploit_config)"""
    goal_erode_px: int | None = None
    """the exploit module's goal cells leave out this many pixel rings of the goal mask's outline
    (`ExploitConfig.goal_erode_px`; none: the learned segmenter's operating point, scaled to the
    camera, else the module's default)"""
    goal_erode_min_px: int | None = ROBOT_MODULE["goal_erode_min_px"]
    """at least this many rings (none: no floor; the robot default 1,
    `xgx.runtime.navigator.ROBOT_MODULE`)"""
    axes_chord_samples: int | None = ROBOT_MODULE["axes_chord_samples"]
    """the exploit module's house-axes estimate votes across this many depth samples
    (`ExploitConfig.axes_chord_samples`; the robot default 8)"""
    threshold: float | None = None
    """the learned segmenter's confidence threshold (none: its checkpoint's operating point,
    else 0.5)"""
    min_component_pixels: int | None = None
    """drop smaller regions of the learned segmenter's mask"""
    segmenter_runtime: SegmenterRuntime | None = None
    """how a checkpoint segmenter's network runs on CPU: eager, torchscript or onnxruntime (none:
    this default, in about 40% less time per frame than torchscript)"""
    policy_runtime: PolicyRuntime | None = None
    """how the policy's step runs on CPU: eager or onnxruntime (none: this default, in about a
    quarter of the time at batch 1, xgx.policy.runtime)"""
    threads: int = 1
    """torch CPU threads"""
    device: Device = "cpu"
    """where the networks run: cpu, cuda or auto"""
    mcap: Path | None = None
    """log every step (frames, poses, exploit map, phase, action) to this MCAP file, at the
    robot's time, for Foxglove (docs/runtime.md)"""


def navigator_of(cfg: ServeConfig) -> Navigator:
    camera = camera_preset(cfg.camera)
    if cfg.hfov_deg is not None:
        camera = replace(camera, hfov_rad=math.radians(cfg.hfov_deg))
    if cfg.camera_height_m is not None:
        camera = replace(camera, height_m=float(cfg.camera_height_m))
    return Navigator(
        cfg.checkpoint,
        camera,
        cfg.segmenter,
        seed=cfg.seed,
        deterministic=cfg.deterministic,
        delta_m=cfg.delta_m,
        exploit_rules=cfg.exploit_rules,
        goal_erode_px=cfg.goal_erode_px,
        goal_erode_min_px=cfg.goal_erode_min_px,
        axes_chord_samples=cfg.axes_chord_samples,
        threshold=cfg.threshold,
        min_component_pixels=cfg.min_component_pixels,
        segmenter_runtime=cfg.segmenter_runtime,
        policy_runtime=cfg.policy_runtime,
        threads=cfg.threads,
        device=cfg.device,
    )


def info(nav: Navigator) -> dict[str, Any]:
    motion = nav.spec.task.motion
    return {
        "protocol": PROTOCOL,
        "checkpoint": nav.checkpoint,
        "camera": asdict(nav.camera),
        "categories": list(CATEGORIES),
        "action_names": list(ACTION_NAMES),
        "motion": {
            "forward_m": motion.forward_m,
            "turn_rad": motion.turn_rad,
            "tilt_step_rad": motion.tilt_step_rad,
        },
        "needs_semantic": nav.segmenter is None,
    }


def _checked_fields(message: dict[str, Any]) -> str:
    op = message["op"]
    if op not in FIELDS:
        raise WireError(f"unknown op {op!r}; expected one of {sorted(FIELDS)}")
    required, optional = FIELDS[op]
    given = set(message) - {"op"}
    if missing := sorted(required - given):
        raise WireError(f"{op}: missing field(s) {missing}")
    if unknown := sorted(given - required - optional):
        raise WireError(f"{op}: unknown field(s) {unknown}; allowed {sorted(required | optional)}")
    return str(op)


def _step(nav: Navigator, m: dict[str, Any]) -> dict[str, Any]:
    semantic = m.get("semantic")
    start = time.perf_counter()
    out = nav.step(
        unpack_array(m["rgb"], "rgb"),
        unpack_array(m["depth"], "depth"),
        m["pose"],
        m["time"],
        None if semantic is None else unpack_array(semantic, "semantic"),
    )
    return {
        "action": out.action,
        "action_name": out.action_name,
        "phase": out.phase,
        "waypoint": None if out.waypoint_xy is None else list(out.waypoint_xy),
        "goal_distance_m": out.goal_distance_m,
        "step": out.step,
        "time": out.time_s,
        "compute_s": time.perf_counter() - start,
    }


def handle(nav: Navigator, raw: bytes) -> tuple[dict[str, Any], bool]:
    """The reply to one raw request, and whether the server should stop (after `close`)."""
    op = "?"
    try:
        message = decode(raw)
        op = _checked_fields(message)
        if op == "info":
            return {"ok": True, **info(nav)}, False
        if op == "reset":
            index = nav.reset(message["goal"], message.get("episode_index"))
            return {"ok": True, "episode_index": index}, False
        if op == "step":
            return {"ok": True, **_step(nav, message)}, False
        return {"ok": True}, True  # close
    except (WireError, NavigatorError) as exc:
        print(f"xgx serve: refused {op}: {exc}", file=sys.stderr, flush=True)
        return {"ok": False, "error": str(exc)}, False
    except Exception as exc:  # a bug: say so, keep serving the robot
        traceback.print_exc()
        return {"ok": False, "error": f"internal error: {type(exc).__name__}: {exc}"}, False


def serve(nav: Navigator, bind: str, poll_ms: int = 200, log: McapLog | None = None) -> int:
    """Answer requests on `bind` until a `close`; returns the number of requests served. Each
    step answered goes to `log` after its reply (a failing log is dropped, the robot served)."""
    context: zmq.Context[zmq.Socket[bytes]] = zmq.Context.instance()
    socket = context.socket(zmq.REP)
    socket.setsockopt(zmq.LINGER, 1000)  # let the last reply (close's) leave
    try:
        try:
            socket.bind(bind)
        except zmq.ZMQError as exc:  # a bad or busy endpoint is bad input (one line, exit 2)
            raise ValueError(f"--bind {bind}: {exc}") from exc
        endpoint = socket.getsockopt_string(zmq.LAST_ENDPOINT)
        print(f"xgx serve: listening on {endpoint}", flush=True)
        served = 0
        while True:
            if not socket.poll(poll_ms):  # a timeout keeps Ctrl-C responsive
                continue
            raw = socket.recv()
            tilt_rad = nav.agent.tilt.tilt_rad  # the frame's: the tilt before its action
            reply, done = handle(nav, raw)
            socket.send(encode(reply))
            served += 1
            if log is not None and "action" in reply:  # a step answered
                try:
                    log.log_served_step(nav, decode(raw), reply, tilt_rad)
                except Exception:
                    traceback.print_exc()
                    print(
                        f"xgx serve: --mcap {log.path} failed; serving on without it",
                        file=sys.stderr,
                    )
                    log = None
            if done:
                return served
    finally:
        socket.close()


def main(argv: list[str]) -> int:
    cfg = tyro.cli(ServeConfig, args=argv)
    nav = navigator_of(cfg)
    log = (
        None
        if cfg.mcap is None
        else McapLog(cfg.mcap, nav.camera, metadata={"source": "xgx serve", **info(nav)}).open()
    )
    try:
        served = serve(nav, cfg.bind, log=log)
    except KeyboardInterrupt:
        print("xgx serve: interrupted", file=sys.stderr)
        return 130
    finally:
        if log is not None:
            log.close()
    print(f"xgx serve: closed after {served} requests", file=sys.stderr)
    return 0
