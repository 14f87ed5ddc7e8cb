"""MCAP logs of the agent's steps, for Foxglove and ROS 2 tooling (issue 19, item 5).

`McapLog` writes one MCAP file (foxglove-sdk's writer, its well-known `foxglove.*` schemas,
protobuf-encoded, so Foxglove's Image, 3D and Map panels show them as they are): `xgx eval --mcap
DIR` one file per episode (`DIR/episode_0003.mcap`), `xgx serve --mcap FILE` one file for the
server's life. Every `log_step` writes one message on each topic but `/xgx/map`:

| topic | schema | frame_id | content |
|---|---|---|---|
| `/camera/rgb` | foxglove.CompressedImage | camera | the colour frame, JPEG (or PNG) |
| `/camera/depth` | foxglove.RawImage | camera | 32FC1 z-depth in metres, 0 = invalid |
| `/camera/calibration` | foxglove.CameraCalibration | camera | the pinhole of the `Camera` |
| `/tf` | foxglove.FrameTransforms | | world -> base_link, base_link -> camera |
| `/xgx/map` | foxglove.Grid | world | the exploit module's local map (steps of the exploit phase) |
| `/xgx/decision` | xgx.Decision (JSON schema) | | episode, step, action, phase, goal, waypoint |

Frames (metres, radians; ROS REP 103): `world` is the frame of the poses (x east, y north, z up
in the simulator; the robot's world / odom / map frame in `xgx serve`). `base_link` is the robot
on the floor: x forward, y left, z up, at (x, y, 0) with yaw about z. `camera` is an optical frame
(x right, y down, z forward, as ROS `*_optical_frame`s), `height_m` above `base_link` and pitched
up by the frame's tilt; depth is z in it. The calibration's principal point is ROS's
(W / 2 - 0.5, H / 2 - 0.5): xgx's image centre W / 2 with pixel centres at u + 0.5.

`/xgx/map`: two uint8 fields per cell, `occupancy` (100 obstacle, 0 none seen, as a ROS
OccupancyGrid) and `goal` (1 goal cell), cells of `cell_m`, the grid's corner posed in `world`
from the episode's start pose (the map's own frame is that pose's [forward, left]).

`/xgx/decision`: `episode_index`, `step` (steps taken this episode, this one included), `action`
(Habitat id), `action_name`, `phase` (explore, exploit, fallback), `goal` (category name),
`waypoint` ({x, y} in `world`, the exploit phase's goal point, or null) and `goal_distance_m`
(the phase switch's, null when the goal is not seen).

Log times (nanoseconds) and each message's `timestamp` are the step's time: in `xgx eval` the
simulated time, step index x `STEP_PERIOD_S` from 0 in each episode's file; in `xgx serve` the
robot's `time`. They increase strictly per topic: a step whose time is not after the last
logged one (an episode whose clock starts again at 0, or two frames of one time) moves after it,
with the rest of its episode: by `STEP_PERIOD_S` at a new episode, by 1 ns within one.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import foxglove
import imageio.v3 as iio
import numpy as np
from foxglove.channels import (
    CameraCalibrationChannel,
    CompressedImageChannel,
    FrameTransformsChannel,
    GridChannel,
    RawImageChannel,
)
from foxglove.mcap import MCAPWriteOptions, MCAPWriter
from foxglove.messages import (
    CameraCalibration,
    CompressedImage,
    FrameTransform,
    FrameTransforms,
    Grid,
    PackedElementField,
    PackedElementFieldNumericType,
    Pose,
    Quaternion,
    RawImage,
    Timestamp,
    Vector2,
    Vector3,
)
from scipy.spatial.transform import Rotation

from xgx.exploit.local_map import LocalMap
from xgx.runtime.navigator import Navigator, goal_waypoint
from xgx.runtime.wire import unpack_array
from xgx.task.camera import Camera
from xgx.task.pose import PoseXYYaw, episode_to_world
from xgx.task.spec import ACTION_NAMES, CATEGORIES

STEP_PERIOD_S = 0.5
"""simulated seconds per step in `xgx eval` logs: a 0.25 m step at 0.5 m/s"""
WORLD, BASE, CAMERA = "world", "base_link", "camera"
TOPICS = {
    "rgb": "/camera/rgb",
    "depth": "/camera/depth",
    "calibration": "/camera/calibration",
    "tf": "/tf",
    "map": "/xgx/map",
    "decision": "/xgx/decision",
}
OBSTACLE = 100
"""`occupancy` of an obstacle cell (ROS OccupancyGrid's 'occupied')"""
DECISION_SCHEMA: dict[str, Any] = {
    "title": "xgx.Decision",
    "type": "object",
    "properties": {
        "episode_index": {"type": "integer"},
        "step": {"type": "integer", "description": "steps taken this episode, this one included"},
        "action": {"type": "integer", "description": "Habitat action id"},
        "action_name": {"type": "string", "enum": list(ACTION_NAMES)},
        "phase": {
            "type": "string",
            "enum": ["explore", "exploit", "fallback", "verify"],
        },
        "goal": {"type": "string", "enum": list(CATEGORIES)},
        "waypoint": {
            "type": ["object", "null"],
            "description": "the exploit phase's goal point, world frame, metres",
            "properties": {"x": {"type": "number"}, "y": {"type": "number"}},
        },
        "goal_distance_m": {"type": ["number", "null"]},
    },
}


@dataclass(frozen=True)
class StepRecord:
    """One control step: the frame the agent acted on and what it decided."""

    time_s: float
    """the frame's time (seconds)"""
    episode_index: int
    step: int
    """steps taken in this episode, this one included"""
    rgb: np.ndarray
    """uint8 (H, W, 3)"""
    depth_m: np.ndarray
    """float32 (H, W, 1) or (H, W), z-depth in metres, 0 = invalid"""
    pose: PoseXYYaw
    """the base in the world frame when the frame was taken"""
    tilt_rad: float
    """the camera's tilt when the frame was taken (positive up)"""
    action: int
    phase: str
    goal: str
    waypoint_xy: tuple[float, float] | None = None
    goal_distance_m: float | None = None
    local_map: LocalMap | None = None
    """the exploit module's map (episode frame), logged when given with `start_pose`"""
    start_pose: PoseXYYaw | None = None
    """the episode's start pose, world frame: the frame of `local_map`"""


def _stamp(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _yaw(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def camera_rotation(tilt_rad: float) -> Rotation:
    """base_link -> the optical camera frame pitched up by `tilt_rad`: its columns are the
    camera's x (right), y (down) and z (forward) axes in base_link."""
    c, s = math.cos(tilt_rad), math.sin(tilt_rad)
    return Rotation.from_matrix([[0.0, s, c], [-1.0, 0.0, 0.0], [0.0, -c, s]])


class McapLog:
    """An MCAP file of steps (see the module docstring): `open()`, `log_step` per step,
    `close()`; or `with McapLog(...) as log:`. `rgb_format` jpeg (small: a robot camera topic's
    usual) or png (lossless). `metadata` goes into an MCAP metadata record named `xgx`."""

    def __init__(
        self,
        path: str | Path,
        camera: Camera,
        *,
        rgb_format: Literal["jpeg", "png"] = "jpeg",
        step_period_s: float = STEP_PERIOD_S,
        metadata: dict[str, Any] | None = None,
    ) -> None:
        self.path = Path(path)
        self.camera = camera
        self.rgb_format = rgb_format
        self.step_period_s = step_period_s
        self.metadata = dict(metadata or {})
        self.steps = 0
        """steps logged so far"""
        self._writer: MCAPWriter | None = None
        self._last_ns: int | None = None
        self._offset_ns = 0
        self._episode: int | None = None

    def open(self) -> McapLog:
        """Create the file (replacing one of that name) and its channels."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # a context of its own: these channels reach this file only (eval opens one per episode)
        self._context = ctx = foxglove.Context()  # kept: channels close with their context
        # compression on the calling thread: the cores are the agent's (one per eval worker)
        options = MCAPWriteOptions(compression_threads=0)
        self._writer = foxglove.open_mcap(
            self.path, allow_overwrite=True, context=ctx, writer_options=options
        )
        self._rgb = CompressedImageChannel(TOPICS["rgb"], context=ctx)
        self._depth = RawImageChannel(TOPICS["depth"], context=ctx)
        self._calibration = CameraCalibrationChannel(TOPICS["calibration"], context=ctx)
        self._tf = FrameTransformsChannel(TOPICS["tf"], context=ctx)
        self._map = GridChannel(TOPICS["map"], context=ctx)
        schema = foxglove.Schema(
            name="xgx.Decision", encoding="jsonschema", data=json.dumps(DECISION_SCHEMA).encode()
        )
        self._decision = foxglove.Channel(
            TOPICS["decision"], schema=schema, message_encoding="json", context=ctx
        )
        facts = {"camera": asdict(self.camera), "step_period_s": self.step_period_s}
        facts.update(self.metadata)
        self._writer.write_metadata("xgx", {k: _text(v) for k, v in facts.items()})
        return self

    def __enter__(self) -> McapLog:
        return self.open() if self._writer is None else self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self, metadata: dict[str, Any] | None = None) -> None:
        """Finish the file (its summary and index); `metadata` (e.g. the episode's metrics)
        goes into a metadata record named `xgx.result`. Closing twice does nothing."""
        if self._writer is None:
            return
        if metadata:
            self._writer.write_metadata("xgx.result", {k: _text(v) for k, v in metadata.items()})
        self._writer.close()
        self._writer = None
        for channel in (self._rgb, self._depth, self._calibration, self._tf, self._map):
            channel.close()
        self._decision.close()

    def log_time_ns(self, time_s: float, episode_index: int) -> int:
        """The log time of a step at `time_s` (see the module docstring: strictly increasing)."""
        ns = round(time_s * 1e9) + self._offset_ns
        floor = 0 if self._last_ns is None else self._last_ns + 1
        if self._last_ns is not None and episode_index != self._episode:
            floor = self._last_ns + round(self.step_period_s * 1e9)
        if ns < floor:
            self._offset_ns += floor - ns
            ns = floor
        self._last_ns, self._episode = ns, episode_index
        return ns

    def log_step(self, s: StepRecord) -> int:
        """Log one step on every topic (`/xgx/map` only with a map); returns its log time."""
        if self._writer is None:
            raise RuntimeError(f"McapLog({self.path}): log_step before open() or after close()")
        ns = self.log_time_ns(s.time_s, s.episode_index)
        stamp = _stamp(ns)
        cam = self.camera
        rgb = iio.imwrite("<bytes>", np.ascontiguousarray(s.rgb), extension=f".{self.rgb_format}")
        self._rgb.log(
            CompressedImage(timestamp=stamp, frame_id=CAMERA, data=rgb, format=self.rgb_format),
            log_time=ns,
        )
        depth = np.ascontiguousarray(s.depth_m, dtype="<f4").reshape(cam.height, cam.width)
        self._depth.log(
            RawImage(
                timestamp=stamp,
                frame_id=CAMERA,
                width=cam.width,
                height=cam.height,
                encoding="32FC1",
                step=4 * cam.width,
                data=depth.tobytes(),
            ),
            log_time=ns,
        )
        self._calibration.log(calibration(cam, stamp), log_time=ns)
        self._tf.log(transforms(s.pose, s.tilt_rad, cam.height_m, stamp), log_time=ns)
        if s.local_map is not None and s.start_pose is not None:
            self._map.log(grid(s.local_map, s.start_pose, stamp), log_time=ns)
        self._decision.log(decision(s), log_time=ns)
        self.steps += 1
        return ns

    def log_sim_step(
        self, env: Any, agent: Any, obs: dict[str, Any], action: int, episode_index: int
    ) -> int:
        """Log the step of `xgx eval`'s loop (`xgx.eval.objectnav.run_episode`): `obs`, the
        observation `agent` acted on with `action`, before `env` executes it. The phase, goal
        distance and map come from an agent that has them (the composite agent), as the trace
        reads them (`xgx.eval.trace.Tracer`). One episode per file: its k-th step (from 0) is
        at k x `step_period_s`."""
        p, start = env.pose, env.start_pose
        log = getattr(agent, "log", None)
        phases = getattr(log, "phases", None)
        phase = phases[-1] if phases else "explore"
        distances = getattr(log, "goal_distance_m", None)
        local = (
            getattr(getattr(agent, "exploit", None), "map", None) if phase != "explore" else None
        )
        start_xyyaw = (start.x_m, start.y_m, start.yaw_rad)
        return self.log_step(
            StepRecord(
                time_s=self.steps * self.step_period_s,
                episode_index=episode_index,
                step=self.steps + 1,
                rgb=obs["rgb"],
                depth_m=obs["depth"],
                pose=(p.x_m, p.y_m, p.yaw_rad),
                tilt_rad=p.tilt_rad,
                action=int(action),
                phase=phase,
                goal=env.episode.object_category,
                waypoint_xy=goal_waypoint(local, obs, start_xyyaw) if phase == "exploit" else None,
                goal_distance_m=float(distances[-1]) if distances else None,
                local_map=local,
                start_pose=start_xyyaw,
            )
        )

    def log_served_step(
        self, nav: Navigator, request: dict[str, Any], reply: dict[str, Any], tilt_rad: float
    ) -> int:
        """Log a step `xgx serve` answered: the decoded `request`, its `reply` and the camera
        tilt the Navigator tracked before it (the frame's); at the robot's time."""
        assert nav.goal is not None and nav.episode_index is not None
        waypoint = reply["waypoint"]
        phase = reply["phase"]
        return self.log_step(
            StepRecord(
                time_s=float(reply["time"]),
                episode_index=nav.episode_index,
                step=int(reply["step"]),
                rgb=unpack_array(request["rgb"], "rgb"),
                depth_m=unpack_array(request["depth"], "depth"),
                pose=(
                    float(request["pose"][0]),
                    float(request["pose"][1]),
                    float(request["pose"][2]),
                ),
                tilt_rad=tilt_rad,
                action=int(reply["action"]),
                phase=phase,
                goal=CATEGORIES[nav.goal],
                waypoint_xy=None if waypoint is None else (waypoint[0], waypoint[1]),
                goal_distance_m=reply["goal_distance_m"],
                local_map=nav.agent.exploit.map if phase != "explore" else None,
                start_pose=nav.start_pose,
            )
        )


def calibration(cam: Camera, stamp: Timestamp) -> CameraCalibration:
    """The `Camera`'s pinhole as ROS's camera_info (pixel centres at integers: the image centre
    W / 2 of xgx, whose pixel centres are at u + 0.5, is W / 2 - 0.5)."""
    cx, cy = cam.cx - 0.5, cam.cy - 0.5
    return CameraCalibration(
        timestamp=stamp,
        frame_id=CAMERA,
        width=cam.width,
        height=cam.height,
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=[cam.fx, 0.0, cx, 0.0, cam.fy, cy, 0.0, 0.0, 1.0],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[cam.fx, 0.0, cx, 0.0, 0.0, cam.fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    )


def transforms(
    pose: PoseXYYaw, tilt_rad: float, height_m: float, stamp: Timestamp
) -> FrameTransforms:
    """world -> base_link (the pose) and base_link -> camera (`height_m` up, pitched up by
    `tilt_rad`)."""
    x, y, yaw = pose
    qx, qy, qz, qw = (float(v) for v in camera_rotation(tilt_rad).as_quat())
    return FrameTransforms(
        transforms=[
            FrameTransform(
                timestamp=stamp,
                parent_frame_id=WORLD,
                child_frame_id=BASE,
                translation=Vector3(x=float(x), y=float(y), z=0.0),
                rotation=_yaw(float(yaw)),
            ),
            FrameTransform(
                timestamp=stamp,
                parent_frame_id=BASE,
                child_frame_id=CAMERA,
                translation=Vector3(x=0.0, y=0.0, z=height_m),
                rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
            ),
        ]
    )


def decision(s: StepRecord) -> dict[str, Any]:
    """The `/xgx/decision` message of a step (`DECISION_SCHEMA`; JSON has no inf: null)."""
    distance = s.goal_distance_m
    return {
        "episode_index": s.episode_index,
        "step": s.step,
        "action": s.action,
        "action_name": ACTION_NAMES[s.action],
        "phase": s.phase,
        "goal": s.goal,
        "waypoint": None if s.waypoint_xy is None else dict(zip("xy", s.waypoint_xy, strict=True)),
        "goal_distance_m": distance if distance is not None and math.isfinite(distance) else None,
    }


def grid(local: LocalMap, start: PoseXYYaw, stamp: Timestamp) -> Grid:
    """The exploit module's map as a foxglove.Grid in the world frame: columns along the map's
    x (start-forward), rows along its y (start-left), the corner cell (0, 0) at the origin."""
    cells = np.stack([np.where(local.obstacles, OBSTACLE, 0), local.goal], axis=-1)
    data = np.ascontiguousarray(cells.astype(np.uint8).transpose(1, 0, 2))  # [iy, ix, field]
    cx, cy = episode_to_world(start, np.array([local.x0, local.y0]))
    uint8 = PackedElementFieldNumericType.Uint8
    return Grid(
        timestamp=stamp,
        frame_id=WORLD,
        pose=Pose(
            position=Vector3(x=float(cx), y=float(cy), z=0.0),
            orientation=_yaw(start[2]),
        ),
        column_count=local.n,
        cell_size=Vector2(x=local.cell_m, y=local.cell_m),
        row_stride=2 * local.n,
        cell_stride=2,
        fields=[
            PackedElementField(name="occupancy", offset=0, type=uint8),
            PackedElementField(name="goal", offset=1, type=uint8),
        ],
        data=data.tobytes(),
    )


def sim_episode_log(mcap_dir: str | Path, env: Any, index: int) -> McapLog:
    """The opened log of `xgx eval`'s episode `index` on `env` (just reset): DIR/episode_K.mcap
    (K with 4 digits), the episode's facts in its metadata."""
    e = env.episode
    facts = {"source": "xgx eval", "episode_index": index, "episode_id": e.episode_id}
    facts.update({"scene_id": e.scene_id, "goal": e.object_category})
    return McapLog(Path(mcap_dir) / f"episode_{index:04d}.mcap", env.camera, metadata=facts).open()


def _text(value: Any) -> str:
    """A metadata value as a string (MCAP metadata maps strings to strings): JSON but for
    strings."""
    return value if isinstance(value, str) else json.dumps(value)
