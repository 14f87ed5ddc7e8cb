"""`Navigator`: the shipped XGX agent outside the simulator, for a robot (issue 19, item 4).

A robot gives, every control step, an RGB-D frame of the declared `Camera`, its pose in a world
(or odom) frame, e.g. from SLAM, and a timestamp; the Navigator answers with a Habitat action id
for the low-level controller, the phase (explore / exploit / fallback) and, in the exploit phase,
the waypoint the exploit module drives to. It is the composite agent `xgx eval --agent policy
--agent-option exploit=true` builds (`xgx.agents.policy_agent.policy_agent`), fed observations
made the way `xgx.envs.objectnav.env` makes them, so on the simulator's frames and poses it takes
the simulator agent's actions (tested through `xgx serve`).

Units and axes (docs/runtime.md has the figure):
- `rgb` uint8 (H, W, 3); `depth` float32 (H, W, 1) or (H, W), metric z-depth in metres, aligned
  to the colour image (0, NaN, inf, negative or outside the camera's [min, max] = invalid);
  `semantic` int (H, W), ObjectNav category id per pixel or -1 (only without a segmenter).
- `pose` (x_m, y_m, yaw_rad): world frame x, y on the floor, z up, yaw counter-clockwise from +x
  (ROS REP 103). The first pose after `reset` is the episode start: GPS and compass are relative
  to it (`xgx.task.pose.gps_compass`, as the environment computes them).
- The camera: a pinhole of the `Camera`'s width, height and HFOV (square pixels, principal point
  at the centre), `height_m` above the floor, level at the episode start (`tilt_rad`) and tilted
  by the look_up / look_down actions the Navigator returns (it assumes they are executed).
- `NavStep.waypoint_xy`: the nearest goal point on the exploit module's map, world frame, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np

from xgx.agents.composite import CompositeAgent
from xgx.agents.policy_agent import policy_agent
from xgx.exploit.camera import agent_pose
from xgx.exploit.inputs import check_depth_m
from xgx.exploit.local_map import LocalMap
from xgx.exploit.module import ExploitRules
from xgx.perception.segmenter import Runtime as SegmenterRuntime
from xgx.policy.runtime import PolicyRuntime
from xgx.task.camera import Camera, camera_preset
from xgx.task.pose import PoseXYYaw, episode_to_world, gps_compass
from xgx.task.spec import ACTION_NAMES, CATEGORIES, STOP, TaskSpec
from xgx.utils.device import Device

Phase = Literal["explore", "exploit", "fallback", "verify"]

ROBOT_MODULE: dict[str, int] = {"goal_erode_min_px": 1, "axes_chord_samples": 8}
"""The exploit module's settings for a real depth sensor, the Navigator's defaults: goal cells
without at least the goal mask's outline (whose depth may be read from the surface beside it),
and the house-axes estimate that survives disparity rounding. On the simulator's exact depth
they change little, under Redwood's depth noise much (results/objectnav/robustness/README.md).
The erosion is a floor: a learned segmenter's operating point that erodes more (its recorded
erosion, scaled to the camera: 15 px at 640x480) wins, since a mask resized from the network's
resolution is wrong at its outline by more than a pixel (results/objectnav/segmenter_camera/)."""


class NavigatorError(ValueError):
    """A refused input (shape, dtype, NaN pose, unknown category, call order): nothing changed."""


@dataclass(frozen=True)
class NavStep:
    """The Navigator's answer to one frame."""

    action: int
    """Habitat action id (`xgx.task.spec`: 0 stop, 1 move_forward, 2/3 turn left/right, 4/5
    look up/down)"""
    action_name: str
    phase: Phase
    """explore (the policy acts), exploit (the exploit module acts), fallback (exploit phase,
    no plan: the policy acts), verify (the exploit module takes a nearer look at an unconfirmed
    goal candidate of a learned segmenter, `xgx.agents.composite`; it never stops)"""
    waypoint_xy: tuple[float, float] | None
    """exploit phase: the goal point the module drives to (world frame, metres); else None"""
    goal_distance_m: float | None
    """the switch's goal distance this frame (metres; None: goal not seen)"""
    step: int
    """steps taken in this episode, this one included"""
    time_s: float


@dataclass(frozen=True)
class RobotSpec:
    """What `policy_agent` reads of an environment (`env.unwrapped.camera`, `.task`), for a
    robot: its camera and the task it enacts."""

    camera: Camera
    task: TaskSpec = field(default_factory=TaskSpec)

    @property
    def unwrapped(self) -> RobotSpec:
        return self


def goal_id(goal: Any) -> int:
    """A goal category (a name of `CATEGORIES` or its id) as its id; NavigatorError otherwise."""
    if isinstance(goal, str) and goal in CATEGORIES:
        return CATEGORIES.index(goal)
    is_int = isinstance(goal, int | np.integer) and not isinstance(goal, bool | np.bool_)
    if is_int and 0 <= int(goal) < len(CATEGORIES):
        return int(goal)
    raise NavigatorError(
        f"unknown goal category {goal!r}; expected one of {list(CATEGORIES)} or 0..{len(CATEGORIES) - 1}"
    )


class Navigator:
    """The XGX agent of `checkpoint` for a robot with `camera` (a `Camera` or a preset name of
    `xgx.task.camera`); see the module docstring. `segmenter` (a checkpoint `.pt` or an external
    `module:factory`, `xgx.perception.external`) gives the goal mask; without one every `step`
    needs `semantic`. `goal_erode_px` and `axes_chord_samples` are the exploit module's
    (`ExploitConfig`; None: the module's own defaults, the simulator benchmark's, or for the
    erosion a learned segmenter's operating point), `goal_erode_min_px` a floor on the erosion
    (frame pixels; None: none), the last two by default `ROBOT_MODULE`'s. `segmenter_runtime`: how a checkpoint segmenter's network runs on
    CPU (`eager`, `torchscript`, or `onnxruntime`, the default, in about 40% less time per frame
    than `torchscript`: `xgx.perception.segmenter.LearnedSegmenter`); `policy_runtime`: how the
    policy's step runs (`eager` or `onnxruntime`, the default, in about a quarter of the time at
    batch 1: `xgx.policy.runtime`). The other arguments are `policy_agent`'s
    options of the same names."""

    def __init__(
        self,
        checkpoint: str | Path,
        camera: Camera | str,
        segmenter: str | None = None,
        *,
        seed: int = 0,
        deterministic: bool = False,
        delta_m: float | None = None,
        exploit_rules: ExploitRules = "default",
        goal_erode_px: int | None = None,
        goal_erode_min_px: int | None = ROBOT_MODULE["goal_erode_min_px"],
        axes_chord_samples: int | None = ROBOT_MODULE["axes_chord_samples"],
        threshold: float | None = None,
        min_component_pixels: int | None = None,
        segmenter_runtime: SegmenterRuntime | None = None,
        policy_runtime: PolicyRuntime | None = None,
        threads: int = 1,
        device: Device = "cpu",
        task: TaskSpec | None = None,
    ) -> None:
        if isinstance(camera, str):
            camera = camera_preset(camera)
        if not isinstance(camera, Camera):
            raise TypeError(f"Navigator: camera must be a Camera or a preset name, not {camera!r}")
        self.camera = camera
        self.spec = RobotSpec(camera, task or TaskSpec())
        self.checkpoint = str(checkpoint)
        self.segmenter = segmenter
        agent = policy_agent(
            self.spec,
            checkpoint=self.checkpoint,
            exploit=True,
            deterministic=deterministic,
            seed=seed,
            delta_m=delta_m,
            segmenter=segmenter,
            segmenter_runtime=segmenter_runtime,
            policy_runtime=policy_runtime,
            threshold=threshold,
            min_component_pixels=min_component_pixels,
            exploit_rules=exploit_rules,
            goal_erode_px=goal_erode_px,
            goal_erode_min_px=goal_erode_min_px,
            axes_chord_samples=axes_chord_samples,
            threads=threads,
            device=device,
        )
        assert isinstance(agent, CompositeAgent)
        self.agent = agent
        self.episodes = 0
        """resets so far: the default episode index of the next one"""
        self.goal: int | None = None
        self.episode_index: int | None = None
        """the index the last `reset` returned (its random stream)"""
        self.steps = 0
        self._start: PoseXYYaw | None = None
        self._last_time: float | None = None
        self._stopped = False

    def reset(self, goal_category: str | int, episode_index: int | None = None) -> int:
        """Start an episode towards `goal_category`; sampling follows episode `episode_index`'s
        random stream (`xgx.utils.seeding`; default: the number of earlier resets), as `xgx eval`
        seeds its episode of that index. Returns the index."""
        goal = goal_id(goal_category)
        if episode_index is None:
            episode_index = self.episodes
        if isinstance(episode_index, bool) or not isinstance(episode_index, int | np.integer):
            raise NavigatorError(f"episode_index must be an integer, got {episode_index!r}")
        self.agent.seed_episode(int(episode_index))
        self.agent.reset()
        self.episodes += 1
        self.goal, self.steps, self.episode_index = goal, 0, int(episode_index)
        self._start, self._last_time, self._stopped = None, None, False
        return int(episode_index)

    def step(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        pose: Any,
        time_s: float,
        semantic: np.ndarray | None = None,
    ) -> NavStep:
        """One frame -> `NavStep`. Refuses (NavigatorError) a frame of another size or dtype, a
        non-finite pose or time, a time before the last one, `semantic` missing without a
        segmenter or given with one, a step before `reset` or after STOP."""
        if self.goal is None:
            raise NavigatorError("step before reset: call reset(goal_category) first")
        if self._stopped:
            raise NavigatorError(f"the episode ended with STOP at step {self.steps}; reset first")
        obs = self.observation(rgb, depth, semantic)
        xyyaw = _pose(pose)
        time_s = _number(time_s, "time")
        if self._last_time is not None and time_s < self._last_time:
            raise NavigatorError(f"time {time_s} is before the last step's {self._last_time}")
        if self._start is None:
            self._start = xyyaw
        obs["gps"], obs["compass"] = gps_compass(self._start, xyyaw)
        action = int(self.agent.act(obs))
        self.steps += 1
        self._last_time = time_s
        self._stopped = action == STOP
        phase = cast(Phase, self.agent.log.phases[-1])
        distance = self.agent.log.goal_distance_m[-1]
        return NavStep(
            action,
            ACTION_NAMES[action],
            phase,
            self._waypoint(obs) if phase == "exploit" else None,
            float(distance) if math.isfinite(distance) else None,
            self.steps,
            time_s,
        )

    def observation(
        self, rgb: np.ndarray, depth: np.ndarray, semantic: np.ndarray | None
    ) -> dict[str, Any]:
        """The checked images as the environment's observation (without gps and compass)."""
        h, w = self.camera.height, self.camera.width
        _check(rgb, "rgb", (h, w, 3), np.dtype(np.uint8))
        if isinstance(depth, np.ndarray) and depth.ndim == 2:
            depth = depth[..., None]
        _check(depth, "depth", (h, w, 1), np.dtype(np.float32))
        try:  # millimetres first: the range below would turn them all into "invalid"
            check_depth_m(depth, "Navigator.step")
        except ValueError as exc:
            raise NavigatorError(str(exc)) from exc
        cam = self.camera
        # the environment's contract: 0 where invalid or outside [min, max] (NaN fails both)
        keep = ((depth >= cam.min_depth_m) & (depth <= cam.max_depth_m)) | (depth == 0)
        if not keep.all():
            depth = np.where(keep, depth, np.float32(0.0))
        assert self.goal is not None
        obs: dict[str, Any] = {
            "rgb": rgb,
            "depth": depth,
            "objectgoal": np.array([self.goal], np.int64),
        }
        if self.segmenter is None:
            if semantic is None:
                raise NavigatorError(
                    "this Navigator has no segmenter: give semantic (H, W) category ids (-1 "
                    "other) with every step, or load one (segmenter=PATH.pt or module:factory)"
                )
            _check(semantic, "semantic", (h, w), None)
            if semantic.dtype.kind not in "iu":
                raise NavigatorError(f"semantic of dtype {semantic.dtype}, expected integer ids")
            obs["semantic"] = semantic
        elif semantic is not None:
            raise NavigatorError(
                f"this Navigator segments with {self.segmenter}: do not give semantic as well"
            )
        return obs

    @property
    def start_pose(self) -> PoseXYYaw | None:
        """The episode's start pose (world frame; None before its first step): the exploit
        module's map is in this pose's frame [forward, left]."""
        return self._start

    def _waypoint(self, obs: dict[str, Any]) -> tuple[float, float] | None:
        assert self._start is not None
        return goal_waypoint(self.agent.exploit.map, obs, self._start)


def goal_waypoint(
    local: LocalMap | None, obs: dict[str, Any], start: PoseXYYaw
) -> tuple[float, float] | None:
    """The goal point of the exploit module's map `local` nearest the agent of `obs` (its gps
    and compass), in the world frame of the episode's `start` pose (metres); None without one."""
    if local is None or not local.goal.any():
        return None
    gx, gy = np.nonzero(local.goal)
    points = local.cell_center(gx, gy)
    x, y, _ = agent_pose(obs["gps"], obs["compass"])
    nearest = points[int(np.argmin(np.hypot(points[:, 0] - x, points[:, 1] - y)))]
    wx, wy = episode_to_world(start, nearest)
    return float(wx), float(wy)


def _check(a: Any, name: str, shape: tuple[int, ...], dtype: np.dtype | None) -> None:
    if not isinstance(a, np.ndarray):
        raise NavigatorError(f"{name} must be a numpy array, got {type(a).__name__}")
    if a.shape != shape:
        raise NavigatorError(f"{name} of shape {a.shape}, expected {shape} (the camera's)")
    if dtype is not None and a.dtype != dtype:
        raise NavigatorError(f"{name} of dtype {a.dtype}, expected {dtype}")


def _number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise NavigatorError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise NavigatorError(f"{name} must be finite, got {value!r}")
    return float(value)


def _pose(pose: Any) -> PoseXYYaw:
    values = list(pose) if isinstance(pose, list | tuple | np.ndarray) else None
    if values is None or len(values) != 3:
        raise NavigatorError(f"pose must be (x_m, y_m, yaw_rad), got {pose!r}")
    x, y, yaw = (_number(v, "pose") for v in values)
    return x, y, yaw
