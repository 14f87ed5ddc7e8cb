"""The composite XGX agent: explorer + phase switch + exploitation module (paper Fig. 2).

Every step the explorer acts first (so a recurrent explorer's state advances on every step,
exploit steps included, DESIGN section 6), the switch decides the phase from the goal mask and
depth, and in the exploit phase the exploit module's action replaces the explorer's unless the
module returns None (counted as a fallback). The goal mask comes from a segmenter
(`predict(rgb, depth) -> (H, W) category ids, -1 other`) or, by default, from the ground-truth
`semantic` observation. A segmenter's goal pixels count only once the goal evidence
(`xgx.exploit.evidence`, `EvidenceConfig`) confirms their cells over several frames; the
ground truth is certain and passes through as it is. With `EvidenceConfig.verify_steps` an
unconfirmed candidate within the switch distance (`GoalEvidence.candidates`) is looked at from
nearer: the exploit module plans to it, without STOP, for up to that many steps (the `verify`
phase), until the evidence confirms it (the switch fires), refutes it, or the look ends (it is
dismissed). Camera tilt is tracked from the executed
look_up / look_down actions (the robot knows its own commands). Works with any explorer with
`reset()` and `act(obs)`; an explorer that has `observe(action)` is told the executed action.

The exploit module may read another camera of the environment than the switch and the explorer
(`FinerView`, `ObjectNavEnv.render_view`): a policy trained on 64x64 frames rendered directly
leaves the module its 128x128 depth and goal mask, rendered only on exploit-phase steps.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from xgx.exploit.camera import PinholeCamera
from xgx.exploit.evidence import EvidenceConfig, GoalEvidence
from xgx.exploit.module import (
    ExploitConfig,
    ExploitModule,
    ExploitRules,
    exploit_config,
    parse_stop_distances,
)
from xgx.exploit.planner import PlannerConfig
from xgx.exploit.switch import PhaseSwitch, SwitchConfig, goal_sighting
from xgx.perception.interface import Segmenter, goal_confidence
from xgx.task.camera import Camera, camera_preset
from xgx.task.spec import LOOK_DOWN, LOOK_UP, STOP, TaskSpec
from xgx.utils.options import declares_options, field_types, typed_options


class Explorer(Protocol):
    def reset(self) -> None: ...

    def act(self, obs: dict[str, np.ndarray]) -> int: ...


@dataclass
class TiltTracker:
    """Camera tilt (radians, positive up) from the executed look actions."""

    initial_rad: float = 0.0
    step_rad: float = np.radians(30.0)
    max_rad: float = np.radians(60.0)
    tilt_rad: float = 0.0

    def reset(self) -> None:
        self.tilt_rad = self.initial_rad

    def observe(self, action: int) -> None:
        if action in (LOOK_UP, LOOK_DOWN):
            sign = 1.0 if action == LOOK_UP else -1.0
            self.tilt_rad = float(
                np.clip(self.tilt_rad + sign * self.step_rad, -self.max_rad, self.max_rad)
            )


@dataclass
class StepLog:
    """Per-step record of the last episode (for viewers and failure analysis)."""

    phases: list[str] = field(default_factory=list)
    """'explore', 'exploit' or 'fallback' (exploit phase, module returned None)"""
    goal_distance_m: list[float] = field(default_factory=list)


@dataclass
class FinerView:
    """The exploit module's observation through another camera of `env`: this step's
    observation with `rgb`, `depth` and `semantic` rendered by `env.unwrapped.render_view`."""

    env: Any
    camera: Camera

    def __call__(self, obs: dict[str, Any]) -> dict[str, Any]:
        return {**obs, **self.env.unwrapped.render_view(self.camera)}


def finer_view(env: Any, camera: str | Camera | None) -> FinerView | None:
    """`FinerView` of `camera` (a preset name or 'WxH': the env's embodiment's camera at that
    resolution; or a `Camera`), or None for the env's own camera (also when `camera` is it)."""
    if camera is None:
        return None
    embodiment = getattr(env.unwrapped, "embodiment", None)
    if isinstance(camera, str):
        cam = camera_preset(camera) if embodiment is None else embodiment.camera(camera)
    else:
        cam = camera
    return None if cam == env.unwrapped.camera else FinerView(env, cam)


class CompositeAgent:
    """XGX's decomposed agent; `teacher` is True on the steps the exploit module chose.
    `exploit_view` (e.g. a `FinerView`) gives the exploit module its observation on exploit
    steps, at the resolution of `exploit_view.camera`; the switch reads `act`'s observation.
    `evidence` configures the goal evidence of a segmenter's masks (default on)."""

    def __init__(
        self,
        explorer: Explorer,
        camera: PinholeCamera,
        switch: SwitchConfig | None = None,
        exploit: ExploitConfig | None = None,
        segmenter: Segmenter | None = None,
        tilt: TiltTracker | None = None,
        task: TaskSpec | None = None,
        exploit_view: FinerView | None = None,
        evidence: EvidenceConfig | None = None,
    ) -> None:
        self.explorer = explorer
        self.camera = camera
        """the camera of `act`'s observation (the switch's)"""
        self.switch = PhaseSwitch(switch, camera)
        self.evidence = GoalEvidence(evidence)
        exploit = exploit or ExploitConfig()
        self.exploit_view: Callable[[dict[str, Any]], dict[str, Any]] | None = exploit_view
        if exploit_view is not None:
            camera = PinholeCamera.from_spec(exploit_view.camera)
        # the module moves and stops the way the environment does
        self.exploit = ExploitModule(camera, exploit if task is None else exploit.for_task(task))
        self.segmenter = segmenter
        self.tilt = tilt or TiltTracker()
        self.teacher = False
        self.stop_owner: str | None = None
        """who may call STOP, for the record (`xgx.policy.stop`; set by `--agent policy`)"""
        self.handover: str | None = None
        """the hand-over preset, for the record (`xgx.exploit.handover`; set by the agents)"""
        self.handover_distance: dict[str, Any] | None = None
        """the switch distance run (metres) and where it came from, for the record (set by
        `--agent policy`: option, checkpoint or preset)"""
        self.operating_point: dict[str, Any] | None = None
        """the learned segmenter's effective operating point and where each setting came from,
        for the record (`xgx.perception.segmenter`; set by `--agent policy`; None: none)"""
        self.stats: Counter[str] = Counter()
        self.log = StepLog()
        self._episode_reasons: Counter[str] = Counter()
        self._last_action: int | None = None
        self._confidence: np.ndarray | None = None
        """this step's goal probabilities (the switch's view), None for certain labels"""
        self._verify_steps: int | None = None
        """steps of the nearer look under way, None when none is"""

    def seed_episode(self, episode_index: int) -> None:
        """Give the explorer, if it samples, episode `episode_index`'s random stream."""
        seed_episode = getattr(self.explorer, "seed_episode", None)
        if seed_episode is not None:
            seed_episode(episode_index)

    def reset(self) -> None:
        self.explorer.reset()
        self.switch.reset()
        self.evidence.reset()
        self.exploit.reset()
        self.tilt.reset()
        self.teacher = False
        self.log = StepLog()
        self._episode_reasons = Counter()
        self._last_action = None
        self._confidence = None
        self._verify_steps = None

    def episode_info(self) -> dict[str, Any]:
        """Per-episode facts for records and failure analysis (merged into eval records)."""
        phases = self.log.phases
        return {
            "exploit_steps": phases.count("exploit"),
            "fallback_steps": phases.count("fallback"),
            "explore_steps": phases.count("explore"),
            "verify_steps": phases.count("verify"),
            "switched": "exploit" in phases or "fallback" in phases,
            "last_phase": phases[-1] if phases else None,
            "stopped_by": phases[-1] if phases and self._last_action == 0 else None,
            "exploit_reasons": dict(self._episode_reasons),
        }

    def goal_mask(self, obs: dict[str, Any]) -> np.ndarray:
        goal = int(np.asarray(obs["objectgoal"]).reshape(-1)[0])
        semantic = (
            obs["semantic"]
            if self.segmenter is None
            else self.segmenter.predict(obs["rgb"], obs["depth"])
        )
        return np.asarray(semantic) == goal

    def confirmed_goal_mask(
        self, obs: dict[str, Any], camera: PinholeCamera, integrate: bool = True
    ) -> np.ndarray:
        """(H, W) bool goal mask of `obs` (seen through `camera`) that the switch and the exploit
        module read: `goal_mask` without goal evidence or when the labels are certain (ground
        truth); else the goal pixels whose cells the evidence confirms, after integrating this
        frame unless `integrate` is False (a second view of the same step)."""
        if self.segmenter is None or not self.evidence.cfg.goal_evidence:
            if integrate:
                self._confidence = None
            return self.goal_mask(obs)
        goal = int(np.asarray(obs["objectgoal"]).reshape(-1)[0])
        confidence = goal_confidence(self.segmenter, obs["rgb"], obs["depth"], goal)
        tilt = self.tilt.tilt_rad
        if integrate:
            self._confidence = confidence if confidence.dtype != np.bool_ else None
            return self.evidence.update(obs, confidence, tilt, camera)
        return self.evidence.confirmed_mask(obs, confidence, tilt, camera)

    def act(self, obs: dict[str, Any]) -> int:
        explore_action = int(self.explorer.act(obs))
        planned = self.propose(obs)
        action = explore_action if planned is None else planned
        self.executed(action)
        return action

    def propose(self, obs: dict[str, Any]) -> int | None:
        """Switch + exploit module on this observation: the exploit module's action, or None
        (explore phase, or exploit phase with no plan: a fallback). Sets `teacher` and logs the
        phase. With `executed`, this is how a trainer that samples the explorer's action itself
        (XGX rollouts) drives the agent."""
        mask = self.confirmed_goal_mask(obs, self.camera)
        was_exploiting = self.switch.exploiting
        exploiting = self.switch.update(mask, obs["depth"])
        planned: int | None = None
        phase = "explore"
        if exploiting:
            self._verify_steps = None  # confirmed: the look is over
            if not was_exploiting:
                self.exploit.reset()  # a new exploit phase starts a new local map
            if self.exploit_view is not None:
                obs = self.exploit_view(obs)
                mask = self.confirmed_goal_mask(obs, self.exploit.camera, integrate=False)
            evidence = self.evidence
            confirmed = evidence.confirmed_near if evidence.active else None
            planned = self.exploit.act(obs, mask, self.tilt.tilt_rad, confirmed=confirmed)
            if self.exploit.last is not None:
                self._episode_reasons[self.exploit.last.reason] += 1
            phase = "fallback" if planned is None else "exploit"
        else:
            planned = self._look_nearer(obs)
            phase = "explore" if planned is None else "verify"
        self.teacher = phase == "exploit"
        self.stats[phase] += 1
        self.log.phases.append(phase)
        self.log.goal_distance_m.append(self.switch.last.distance_m)
        return None if planned is None else int(planned)

    def _look_nearer(self, obs: dict[str, Any]) -> int | None:
        """The `verify` phase: the exploit module's action towards an unconfirmed candidate
        within the switch distance (`EvidenceConfig.verify_steps`), or None (no look under way or
        starting, or it ended: its candidates are dismissed). Never STOP: only a confirmed goal
        is stopped at, after the switch fires."""
        cfg = self.evidence.cfg
        if cfg.verify_steps <= 0 or self._confidence is None or not self.evidence.active:
            return None
        tilt = self.tilt.tilt_rad
        if self._verify_steps is None:
            candidate = self.evidence.candidate_mask(obs, self._confidence, tilt, self.camera)
            sighting = goal_sighting(candidate, obs["depth"], self.switch.cfg)
            if not sighting.seen or sighting.distance_m > self.switch.cfg.delta_m:
                return None
            self._verify_steps = 0
            self.exploit.reset()
        elif self._verify_steps >= cfg.verify_steps:  # the look is over, unconfirmed
            self._end_look()
            return None
        camera, confidence = self.camera, self._confidence
        if self.exploit_view is not None:
            obs = self.exploit_view(obs)
            camera = self.exploit.camera
            goal = int(np.asarray(obs["objectgoal"]).reshape(-1)[0])
            assert self.segmenter is not None  # a confidence came from it
            confidence = goal_confidence(self.segmenter, obs["rgb"], obs["depth"], goal)
        mask = self.evidence.candidate_mask(obs, confidence, tilt, camera, with_confirmed=True)
        near = self.evidence.candidate_or_confirmed_near
        planned = self.exploit.act(obs, mask, tilt, confirmed=near)
        if self.exploit.last is not None:
            self._episode_reasons[f"verify_{self.exploit.last.reason}"] += 1
        if planned is None or planned == STOP:  # nothing to plan to, or there and unconfirmed
            self._end_look()
            return None
        self._verify_steps += 1
        return int(planned)

    def _end_look(self) -> None:
        """The look ends unconfirmed: its candidates are dismissed."""
        self.evidence.dismiss()
        self._verify_steps = None

    def executed(self, action: int) -> None:
        """The action executed this step: tracks the tilt and tells the explorer."""
        self._last_action = int(action)
        self.tilt.observe(int(action))
        observe = getattr(self.explorer, "observe", None)
        if observe is not None:
            observe(int(action))


class NullExplorer:
    """The explorer of a composite agent driven through `propose` / `executed` (the policy acts
    outside, e.g. in the trainer's process)."""

    def reset(self) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> int:
        raise RuntimeError("NullExplorer.act: drive this agent with propose() and executed()")


class ScanExplorer:
    """The last-mile benchmark's explorer: turns on the spot for one full rotation (to find the
    goal again), then calls STOP (gives up) rather than spinning until the step limit."""

    def __init__(self, turns_before_stop: int = 12) -> None:
        self.turns_before_stop = turns_before_stop
        self._turns = 0

    def reset(self) -> None:
        self._turns = 0

    def act(self, obs: dict[str, np.ndarray]) -> int:
        self._turns += 1
        return 2 if self._turns <= self.turns_before_stop else 0  # turn_left, then stop

    def observe(self, action: int) -> None:
        if action != 2:  # the exploit module moved: start a fresh rotation next time
            self._turns = 0


def camera_of(env: Any) -> PinholeCamera:
    return PinholeCamera.from_spec(env.unwrapped.camera)


def task_of(env: Any) -> TaskSpec:
    """The task spec an environment declares (`env.unwrapped.task`)."""
    task = env.unwrapped.task
    assert isinstance(task, TaskSpec), f"{type(env.unwrapped).__name__}.task is not a TaskSpec"
    return task


def tilt_of(env: Any) -> TiltTracker:
    motion = task_of(env).motion
    initial = float(env.unwrapped.camera.tilt_rad)
    return TiltTracker(initial, float(motion.tilt_step_rad), float(motion.max_tilt_rad), initial)


TASK_PLANNER_FIELDS = ("agent_radius_m", "step_m", "turn_rad")
"""planner fields the environment's task sets (`PlannerConfig.for_task`): not options"""


def lastmile_option_types() -> dict[str, Any]:
    """The options of `exploit_lastmile` and their types: the scalar fields of `SwitchConfig`,
    `PlannerConfig`, `ExploitConfig` and `EvidenceConfig` (the first one holding a name wins, as
    it is set), `stop_distances` and `exploit_rules`."""
    found: dict[str, Any] = {}
    for cls, exclude in (
        (ExploitConfig, ("planner", "stop_distance_by_category_m", "category_names")),
        (PlannerConfig, TASK_PLANNER_FIELDS),
        (SwitchConfig, ()),
        (EvidenceConfig, ()),
    ):
        found.update(field_types(cls, exclude))
    return {
        **found,
        "stop_distances": str,
        "exploit_rules": ExploitRules,
        "exploit_camera": str | None,
    }


@declares_options(lastmile_option_types)
def exploit_lastmile(env: Any, **options: Any) -> CompositeAgent:
    """`--agent exploit_lastmile`: the exploit module with a turning explorer. Options:
    the fields of `SwitchConfig`, `ExploitConfig`, `PlannerConfig` and `EvidenceConfig` by name
    (`delta_m`, `min_goal_fraction`, `stop_measure`, `stop_distance_m`, `forward_cone_rad`,
    `goal_evidence`, `confirm_frames`, ...: the evidence acts on a segmenter's masks only),
    `stop_distances` ('calibrated', the default: the per-category table of the stop measure;
    'fixed': `stop_distance_m` for every category; or 'bed=1.0,chair=1.05,...', see
    `xgx.exploit.module.parse_stop_distances`) and `exploit_rules` ('default', or 'paper': start
    from the paper's rules, `xgx.exploit.module.paper_exploit_config`, before the other options)
    and `exploit_camera` (a camera preset or WxH: the module reads that camera's frames, rendered
    on exploit steps, `FinerView`; default the env's). Values are text or objects, coerced by
    the fields' types (`xgx.utils.options`)."""
    typed = typed_options(options, lastmile_option_types(), "exploit_lastmile")
    view = finer_view(env, typed.pop("exploit_camera", None))
    exploit = exploit_config(typed.pop("exploit_rules", "default"))
    stop_distances = typed.pop("stop_distances", None)
    switch_keys = set(field_types(SwitchConfig))
    planner_keys = set(field_types(PlannerConfig)) - switch_keys
    switch = SwitchConfig(**{k: typed.pop(k) for k in list(typed) if k in switch_keys})
    evidence_keys = set(field_types(EvidenceConfig))
    evidence = EvidenceConfig(**{k: typed.pop(k) for k in list(typed) if k in evidence_keys})
    planner = {k: typed.pop(k) for k in list(typed) if k in planner_keys}
    if stop_distances is not None:
        typed["stop_distance_by_category_m"] = parse_stop_distances(stop_distances)
    exploit = dataclasses.replace(  # what is left are ExploitConfig's fields
        exploit, planner=dataclasses.replace(exploit.planner, **planner), **typed
    )
    return CompositeAgent(
        ScanExplorer(),
        camera_of(env),
        switch,
        exploit,
        tilt=tilt_of(env),
        task=task_of(env),
        exploit_view=view,
        evidence=evidence,
    )


def with_segmenter(agent: Any, segmenter: Segmenter) -> Any:
    """Give a `CompositeAgent` its goal mask from `segmenter` (returns the agent)."""
    agent.segmenter = segmenter
    return agent


@declares_options(lastmile_option_types)
def exploit_lastmile_learned(
    env: Any,
    checkpoint: str | None = None,
    segmenter: str | None = None,
    threshold: float | None = None,
    min_component_pixels: int | None = None,
    segmenter_runtime: str | None = None,
    **options: Any,
) -> Any:
    """`--agent exploit_lastmile_learned`: `exploit_lastmile` whose goal mask comes from
    `segmenter.predict(rgb, depth)`. Options: `checkpoint=PATH.pt` (the learned segmenter) or
    `segmenter=module:factory` (an external one, `xgx.perception.external`),
    `segmenter_runtime` (how the checkpoint's network runs on CPU: `eager`, `torchscript` or
    `onnxruntime`, the default; `xgx.perception.segmenter.LearnedSegmenter`), `threshold`
    (confidence), `min_component_pixels` (drop smaller regions of the learned mask), and every
    option of `exploit_lastmile`. With goal evidence (the default) the learned segmenter's
    per-pixel probabilities feed the evidence; `threshold` and `min_component_pixels` shape its
    labels, which the switch reads only with `goal_evidence=false`. The operating point
    (those two, `goal_evidence`, `confirm_frames`, `confirm_probability`, `goal_erode_px`) is
    the one the checkpoint records unless an option gives a setting, as for `--agent policy`
    (`xgx.agents.policy_agent.effective_operating_point`); the agent's `operating_point` says
    what it runs with."""
    from xgx.agents.policy_agent import (
        EVIDENCE_SETTINGS,
        effective_operating_point,
        with_frame_erosion,
    )
    from xgx.perception.external import load_segmenter  # torch, only for this agent

    if (checkpoint is None) == (segmenter is None):
        raise ValueError("exploit_lastmile_learned: give exactly one of checkpoint= or segmenter=")
    spec = checkpoint if checkpoint is not None else str(segmenter)
    given = {k: options.pop(k, None) for k in (*EVIDENCE_SETTINGS, "goal_erode_px")}
    given = typed_options(
        {k: v for k, v in given.items() if v is not None},
        lastmile_option_types(),
        "exploit_lastmile_learned",
    )
    goal_source = load_segmenter(spec, threshold, min_component_pixels, runtime=segmenter_runtime)
    point = effective_operating_point(
        goal_source,
        {"threshold": threshold, "min_component_pixels": min_component_pixels, **given},
    )
    point = with_frame_erosion(point, goal_source, camera_of(env).width)
    module = {k: point[k] for k in EVIDENCE_SETTINGS}
    module["goal_erode_px"] = point["goal_erode_frame_px"]
    agent = exploit_lastmile(env, **options, **module)
    agent.operating_point = point
    return with_segmenter(agent, goal_source)
