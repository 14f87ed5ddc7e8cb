"""A trained exploration policy as an agent (`xgx eval --agent policy`), alone or with the
exploit module (`--agent-option exploit=true`: XGX's decomposition at inference).

`PolicyExplorer` steps the recurrent policy on one environment: it keeps the GRU state and the
previous action, samples from the policy (or takes the argmax), and is told the action that was
actually executed through `observe(action)`, so that inside the composite agent its GRU runs every
step with the executed action as the previous action (DESIGN section 6), exploit steps included.
Checkpoints are any file with `policy_config` and `model` (IL and RL checkpoints both are).
A checkpoint records the embodiment it was trained with (`xgx.task.embodiment`; none recorded:
habitat); run in an environment of another, `policy_agent` warns on stderr, naming both.
With a learned segmenter the agent runs at the operating point its checkpoint records unless
an option says otherwise (`effective_operating_point`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from xgx.agents.composite import CompositeAgent, camera_of, task_of, tilt_of
from xgx.exploit.evidence import EvidenceConfig
from xgx.exploit.handover import HandoverPreset, module_fields
from xgx.exploit.handover import handover as handover_configs
from xgx.exploit.module import ExploitConfig, ExploitRules
from xgx.perception.interface import Segmenter
from xgx.perception.segmenter import Runtime as SegmenterRuntime
from xgx.policy.actor_critic import RecurrentActorCritic
from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.policy.runtime import DEFAULT_POLICY_RUNTIME, PolicyRuntime, PolicyStep
from xgx.policy.stop import (
    StopOwner,
    StopOwnerError,
    check_owner_name,
    check_stop_owner,
    explorer_may_stop,
    forbidden_actions,
    owner_of,
)
from xgx.task.embodiment import mismatch_warning, recorded_embodiment
from xgx.task.spec import MOVE_FORWARD
from xgx.utils.checkpoint import CheckpointError, read_checkpoint
from xgx.utils.device import Device, resolve_device
from xgx.utils.options import check_choice
from xgx.utils.seeding import episode_seed

OBS_KEYS = ("rgb", "depth", "objectgoal", "gps", "compass")
EVIDENCE_SETTINGS = ("goal_evidence", "confirm_frames", "confirm_probability", "verify_steps")
"""the operating point's settings that are `EvidenceConfig` fields"""


def obs_to_batch(obs: dict[str, Any]) -> dict[str, torch.Tensor]:
    """One environment's observation -> a batch of one (the policy's input keys only)."""
    return {k: torch.as_tensor(np.asarray(obs[k])).unsqueeze(0) for k in OBS_KEYS if k in obs}


def policy_config_from_dict(d: dict[str, Any]) -> PolicyConfig:
    known = {f.name for f in fields(PolicyConfig)}
    values = {k: v for k, v in d.items() if k in known}
    if "image_hw" in values:
        values["image_hw"] = tuple(values["image_hw"])
    return PolicyConfig(**values)


def load_policy(
    path: str | Path,
    device: torch.device | str = "cpu",
    stop_owner: str | None = None,
    convert_stop: bool = False,
) -> tuple[RecurrentActorCritic, PolicyConfig]:
    """The policy of a checkpoint (IL or RL, written on any device), on `device`, in eval mode,
    under `stop_owner` (None: the one it was trained with; another one only with
    `convert_stop`, else `StopOwnerError`): under `exploit` its STOP logit is -inf."""
    state = read_checkpoint(Path(path), required={"model", "policy_config"})
    owner = check_stop_owner(
        owner_of(state), stop_owner or owner_of(state), convert_stop, str(path)
    )
    cfg = policy_config_from_dict(state["policy_config"])
    policy = build_objectnav_policy(cfg)
    try:
        policy.load_state_dict(state["model"])
    except RuntimeError as exc:
        first = str(exc).splitlines()[0]
        raise CheckpointError(f"checkpoint {path} does not fit its policy config: {first}") from exc
    policy.forbid_actions(forbidden_actions(owner))
    policy.to(device).eval()
    return policy, cfg


def checkpoint_stop_owner(path: str | Path) -> StopOwner:
    """The `stop_owner` a checkpoint was trained with (`xgx.policy.stop.owner_of`)."""
    return owner_of(read_checkpoint(Path(path), required={"model"}))


def checkpoint_handover(path: str | Path) -> HandoverPreset:
    """The hand-over an `xgx train` checkpoint was trained with (`exploit.handover` of its
    config); 'xgx' for IL checkpoints and for runs from before the presets existed."""
    config = read_checkpoint(Path(path), required={"model"}).get("train_config") or {}
    exploit = config.get("exploit")
    recorded = exploit.get("handover") if isinstance(exploit, dict) else None
    return "frontier" if recorded == "frontier" else "xgx"


def checkpoint_handover_distance(path: str | Path, handover: str) -> float | None:
    """The hand-over distance the checkpoint's `inference` record chose for `handover` (metres,
    `export_policy`'s `inference`), or None: none recorded, or recorded for another preset."""
    recorded = read_checkpoint(Path(path), required={"model"}).get("inference") or {}
    if recorded.get("handover") != handover or recorded.get("delta_m") is None:
        return None
    return float(recorded["delta_m"])


def export_policy(
    checkpoint: str | Path,
    out: str | Path,
    convert_stop_to: StopOwner | None = None,
    inference: Mapping[str, Any] | None = None,
) -> Path:
    """An IL or RL checkpoint without optimiser state and training curve (a third of the size),
    for shipping: what `load_policy` needs, plus where it came from (`exported_from`, its
    sha256, the training config and progress).

    `convert_stop_to`: the explicit conversion to another STOP ownership, written into the
    export (its `stop_owner`; the weights are unchanged, the conversion only masks or unmasks
    the STOP logit, `xgx.policy.stop`) with `stop_owner_converted_from` saying what it was
    trained with, so the export runs under the new ownership without `convert_stop`.

    `inference`: settings chosen for running the export, recorded as its `inference` and used
    by `policy_agent` where no option gives them: `handover` (the preset they apply to) and
    `delta_m` (its hand-over distance, metres), with `chosen_on` saying where they were
    measured."""
    from xgx.utils.hashing import file_sha256

    state = read_checkpoint(Path(checkpoint), required={"model", "policy_config"})
    keep = (
        "kind",
        "version",
        "policy_config",
        "model",
        "train_config",
        "progress",
        "stop_owner",
        "stop_owner_converted_from",
        "embodiment",
        "inference",
    )
    slim = {k: state[k] for k in keep if k in state}
    slim["exported_from"] = str(checkpoint)
    slim["exported_from_sha256"] = file_sha256(checkpoint)
    trained = owner_of(state)
    if convert_stop_to is not None and check_owner_name(convert_stop_to) != trained:
        slim["stop_owner"] = convert_stop_to
        slim["stop_owner_converted_from"] = state.get("stop_owner_converted_from", trained)
    if inference is not None:
        check_choice("hand-over preset", inference.get("handover"), HandoverPreset)
        if not float(inference["delta_m"]) > 0:
            raise ValueError(f"inference delta_m must be > 0, not {inference['delta_m']}")
        slim.pop("inference", None)  # after the rest, where the committed export has it
        slim["inference"] = dict(inference)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(slim, out)
    return out


def warn_embodiment(checkpoint: str | Path, running: Any) -> str | None:
    """Warn on stderr (one line, returned too) when `checkpoint` was trained with another
    embodiment than `running` (`xgx.task.embodiment.mismatch_warning`)."""
    state = read_checkpoint(Path(checkpoint), required={"model"})
    line = mismatch_warning(recorded_embodiment(state, str(checkpoint)), running, str(checkpoint))
    if line is not None:
        print(line, file=sys.stderr)
    return line


class PolicyExplorer:
    """Steps a recurrent policy on one environment (see the module docstring)."""

    def __init__(
        self,
        policy: RecurrentActorCritic,
        deterministic: bool = False,
        seed: int = 0,
        runtime: PolicyRuntime = "eager",
        temperature: float = 1.0,
        unstick_m: float = 0.0,
    ) -> None:
        if not temperature > 0:
            raise ValueError(
                f"temperature must be > 0 (argmax is deterministic=true): {temperature}"
            )
        self.policy = policy
        self.step = PolicyStep(policy, runtime)
        """the policy's step as `runtime` runs it (`xgx.policy.runtime`)"""
        self.deterministic = deterministic
        self.temperature = float(temperature)
        """samples from softmax(logits / temperature): 1 is the policy's own distribution,
        below 1 sharper (towards argmax, `deterministic`)"""
        self.unstick_m = float(unstick_m)
        """> 0: after a MOVE_FORWARD that moved the agent less than this (metres, by GPS), the
        next action is not MOVE_FORWARD (its probability set to 0, the rest renormalised); 0:
        off"""
        self.stop_owner: str | None = None
        """who may call STOP (`xgx.policy.stop`); the policy's head masks what it forbids"""
        self.seed = seed
        self.generator = torch.Generator().manual_seed(seed)
        self.reset()

    def seed_episode(self, episode_index: int) -> None:
        """Sample episode `episode_index` from its own stream (`xgx.utils.seeding`)."""
        self.generator.manual_seed(episode_seed(self.seed, episode_index))

    def reset(self) -> None:
        device = self.policy.device
        self.hidden = self.policy.initial_hidden(1)
        self.prev_action = torch.zeros(1, dtype=torch.long, device=device)
        self.start = torch.ones(1, dtype=torch.bool, device=device)
        self.last_probs: np.ndarray | None = None
        self._last_gps: np.ndarray | None = None

    @torch.no_grad()
    def act(self, obs: dict[str, Any]) -> int:
        device = self.policy.device
        batch = {k: v.to(device) for k, v in obs_to_batch(obs).items()}
        logits, _, self.hidden = self.step(batch, self.hidden, self.start, self.prev_action)
        if self.temperature != 1.0:  # a forbidden action's -inf stays -inf
            logits = logits / self.temperature
        probs = torch.softmax(logits[0], -1).cpu()  # sampled on the CPU, whatever the device
        if self.unstick_m > 0 and self._blocked(obs) and probs[MOVE_FORWARD] < 1:
            probs[MOVE_FORWARD] = 0.0
            probs = probs / probs.sum()
        self.last_probs = probs.numpy()
        if self.deterministic:
            action = int(probs.argmax())
        else:
            action = int(torch.multinomial(probs, 1, generator=self.generator))
        self.observe(action)
        return action

    def _blocked(self, obs: dict[str, Any]) -> bool:
        """Whether the last executed action was a MOVE_FORWARD that moved less than
        `unstick_m` (GPS, metres); remembers this step's position for the next."""
        gps = np.asarray(obs["gps"], dtype=np.float64).reshape(-1)[:2]
        last, self._last_gps = self._last_gps, gps
        if last is None or int(self.prev_action[0]) != MOVE_FORWARD:
            return False
        return bool(np.hypot(*(gps - last)) < self.unstick_m)

    def observe(self, action: int) -> None:
        """The action executed this step (the exploit module's on its steps)."""
        device = self.policy.device
        self.prev_action = torch.tensor([int(action)], device=device)
        self.start = torch.zeros(1, dtype=torch.bool, device=device)


def policy_agent(
    env: Any,
    checkpoint: str | None = None,
    exploit: bool | None = None,
    deterministic: bool = False,
    seed: int = 0,
    delta_m: float | None = None,
    policy: RecurrentActorCritic | None = None,
    explorer_stop: bool | None = None,
    stop_owner: StopOwner | None = None,
    convert_stop: bool = False,
    threads: int = 1,
    segmenter: str | None = None,
    segmenter_runtime: SegmenterRuntime | None = None,
    policy_runtime: PolicyRuntime | None = None,
    threshold: float | None = None,
    min_component_pixels: int | None = None,
    goal_evidence: bool | None = None,
    confirm_frames: int | None = None,
    confirm_probability: float | None = None,
    verify_steps: int | None = None,
    exploit_rules: ExploitRules = "default",
    device: Device = "cpu",
    handover: HandoverPreset | None = None,
    goal_erode_px: int | None = None,
    axes_chord_samples: int | None = None,
    goal_erode_min_px: int | None = None,
    temperature: float = 1.0,
    unstick_m: float = 0.0,
) -> PolicyExplorer | CompositeAgent:
    """`--agent policy`: options `checkpoint` (path), `exploit` (decomposition at inference;
    default: on where only the exploit module stops, `stop_owner=exploit`, else off),
    `deterministic` (argmax), `seed` (sampling), `temperature` (sampling from
    softmax(logits / temperature): 1, the default, is the policy's own distribution; below 1
    sharper, between it and `deterministic`), `unstick_m` (> 0: after a MOVE_FORWARD that moved
    less than this, by GPS, the explorer's next action is not MOVE_FORWARD; 0, the default:
    off), `delta_m` (the switch distance; default: the
    checkpoint's `inference` record for the hand-over in use, `checkpoint_handover_distance`,
    else the hand-over preset's, 2.5 m for 'xgx', 5 m for 'frontier'; the summary's
    `handover_distance` says which),
    `stop_owner` (who may call STOP, `xgx.policy.stop`; default: the one the checkpoint was
    trained with; another one is an error unless `convert_stop=true`), `explorer_stop` (false:
    the conversion to `stop_owner=exploit`, only the exploit module stops, as the frontier
    expert's demonstrations do; true: the explorer may stop, an error on a checkpoint trained
    with `exploit`), `threads` (torch CPU threads: one step of one
    environment gains nothing from more, and several evaluations side by side lose a lot),
    `policy_runtime` (how the policy's step runs on CPU, `xgx.policy.runtime`: `eager` or
    `onnxruntime`; default `onnxruntime` for a policy loaded from `checkpoint`, `eager` for one
    passed in, whose weights may still change),
    `segmenter` (with `exploit`: the switch and the exploit module see the goal through this
    learned segmenter checkpoint, or an external `module:factory`, instead of the simulator's
    labels; `segmenter_runtime`: how its network runs on CPU, `eager`, `torchscript` or
    `onnxruntime` (the default), `xgx.perception.segmenter.LearnedSegmenter`), its operating
    point (`xgx.perception.segmenter`): `threshold` and
    `min_component_pixels` (the labels, as `xgx segmenter eval`), `goal_evidence` (false: act on
    each frame's segmenter pixels as they come, `xgx.exploit.evidence`), `confirm_frames` and
    `confirm_probability` (the goal evidence's), `verify_steps` (the nearer look at an
    unconfirmed candidate, `xgx.agents.composite`) and `goal_erode_px` (below); each None by
    default: the one the segmenter's checkpoint records, else threshold 0.5, no region filter,
    `EvidenceConfig`'s and `ExploitConfig`'s defaults (always those for a `module:factory`
    segmenter, which has no checkpoint); a value given
    always wins, and the agent's `operating_point` says what it runs with and where each
    setting came from (`effective_operating_point`; None without a segmenter), `exploit_rules`
    ('default', 'paper' or 'clear_line': `xgx.exploit.module.exploit_config`), `device` (where
    the policy runs: cpu, cuda or auto; `xgx eval --device` sets it; a policy passed in stays
    where it is), `handover` (`xgx.exploit.handover`: 'xgx', the paper's switch on the goal's
    z-depth, or 'frontier', the frontier expert's on its range, 5 m, with the expert's larger
    map; default: the one the checkpoint was trained with, `checkpoint_handover`),
    `goal_erode_px` and `axes_chord_samples` (the exploit module's, `ExploitConfig`, in frame
    pixels; None: the rules', or with a learned segmenter for `goal_erode_px` its operating
    point's, which counts the segmenter's pixels and is scaled to the frame's,
    `with_frame_erosion`), and `goal_erode_min_px` (None: none; a floor on that erosion, in
    frame pixels: the module runs the larger of the two, as the robot's Navigator does for depth
    noise at the mask's outline, `xgx.runtime.navigator.ROBOT_MODULE`)."""
    if explorer_stop is False:
        if stop_owner not in (None, "exploit"):
            raise ValueError(f"explorer_stop=false contradicts stop_owner={stop_owner}")
        stop_owner, convert_stop = "exploit", True
    loaded = policy is None
    if policy is None:  # the `xgx eval` path; a trainer passing its policy keeps its threads
        torch.set_num_threads(int(threads))
        if checkpoint is None:
            raise ValueError("--agent policy needs --agent-option checkpoint=PATH")
        policy, _ = load_policy(checkpoint, resolve_device(device), stop_owner, convert_stop)
    elif stop_owner is not None:
        policy.forbid_actions(forbidden_actions(stop_owner))
    owner = stop_owner or ("exploit" if policy.forbidden_actions else "explorer")
    if checkpoint is not None and stop_owner is None:
        owner = checkpoint_stop_owner(checkpoint)
    if checkpoint is not None and hasattr(env.unwrapped, "embodiment"):
        warn_embodiment(checkpoint, env.unwrapped.embodiment)
    if explorer_stop is True and not explorer_may_stop(owner):
        raise StopOwnerError(
            f"explorer_stop=true: {checkpoint or 'the policy'} has no STOP (stop_owner={owner})"
        )
    if exploit is None:  # an explorer without STOP needs the module that stops
        exploit = not explorer_may_stop(owner)
    if not exploit and not explorer_may_stop(owner):
        raise ValueError(f"stop_owner={owner}: only the exploit module stops, so exploit=true")
    if policy_runtime is None:
        policy_runtime = DEFAULT_POLICY_RUNTIME if loaded else "eager"
    explorer = PolicyExplorer(policy, deterministic, seed, policy_runtime, temperature, unstick_m)
    explorer.stop_owner = owner
    if not exploit:
        if segmenter is not None or segmenter_runtime is not None:
            raise ValueError(
                "--agent policy: segmenter= needs exploit=true (only the switch sees it)"
            )
        return explorer
    given: dict[str, Any] = {
        "threshold": threshold,
        "min_component_pixels": min_component_pixels,
        "goal_evidence": goal_evidence,
        "confirm_frames": confirm_frames,
        "confirm_probability": confirm_probability,
        "verify_steps": verify_steps,
        "goal_erode_px": goal_erode_px,
    }
    evidence: dict[str, Any] = {k: given[k] for k in EVIDENCE_SETTINGS if given[k] is not None}
    goal_source, point = None, None
    if segmenter is not None:
        from xgx.perception.external import load_segmenter

        goal_source = load_segmenter(
            segmenter, threshold, min_component_pixels, runtime=segmenter_runtime
        )
        point = with_frame_erosion(
            effective_operating_point(goal_source, given), goal_source, camera_of(env).width
        )
        evidence = {k: point[k] for k in EVIDENCE_SETTINGS}
        goal_erode_px = point["goal_erode_frame_px"]
    if handover is None:
        handover = "xgx" if checkpoint is None else checkpoint_handover(checkpoint)
    delta_from = "option" if delta_m is not None else "preset"
    if delta_m is None and checkpoint is not None:
        delta_m = checkpoint_handover_distance(checkpoint, handover)
        delta_from = "preset" if delta_m is None else "checkpoint"
    fields = module_fields(goal_erode_px=goal_erode_px, axes_chord_samples=axes_chord_samples)
    switch, exploit_cfg = handover_configs(handover, exploit_rules, delta_m, **fields)
    if goal_erode_min_px is not None and exploit_cfg.goal_erode_px < int(goal_erode_min_px):
        exploit_cfg = replace(exploit_cfg, goal_erode_px=int(goal_erode_min_px))
    if point is not None:  # what the module runs, floor included
        point = {**point, "goal_erode_frame_px": exploit_cfg.goal_erode_px}
    agent = CompositeAgent(
        explorer,
        camera_of(env),
        switch,
        exploit_cfg,
        segmenter=goal_source,
        tilt=tilt_of(env),
        task=task_of(env),
        evidence=EvidenceConfig(**evidence),
    )
    agent.stop_owner = owner
    agent.handover = handover
    agent.handover_distance = {"delta_m": switch.delta_m, "from": delta_from}
    # what the goal is seen with, for the record (the eval summary reads it)
    agent.operating_point = point
    return agent


def effective_operating_point(segmenter: Segmenter, given: Mapping[str, Any]) -> dict[str, Any]:
    """The operating point an agent runs `segmenter` with (`xgx.perception.segmenter`): each
    of `OPERATING_POINT_SETTINGS` as `given` (not None), else as the segmenter's checkpoint
    records it, else the default (`LABEL_DEFAULTS`, `EvidenceConfig`'s), with `from`: which of
    'option', 'checkpoint', 'default' for each. The labels' settings are None ('not applicable')
    for a segmenter not loaded from a checkpoint (a `module:factory` sets its own)."""
    from xgx.perception.segmenter import (
        LABEL_DEFAULTS,
        OPERATING_POINT_SETTINGS,
        LearnedSegmenter,
        operating_setting,
    )

    recorded = segmenter.operating_point if isinstance(segmenter, LearnedSegmenter) else None
    evidence = EvidenceConfig()
    defaults = {
        **LABEL_DEFAULTS,
        **{k: getattr(evidence, k) for k in EVIDENCE_SETTINGS},
        "goal_erode_px": ExploitConfig().goal_erode_px,
    }
    values: dict[str, Any] = {}
    sources: dict[str, str] = {}
    for key in OPERATING_POINT_SETTINGS:
        values[key], sources[key] = operating_setting(recorded, key, given.get(key), defaults[key])
    if isinstance(segmenter, LearnedSegmenter):  # as it runs (resolved the same way on loading)
        values["threshold"] = segmenter.threshold
        values["min_component_pixels"] = segmenter.min_component_pixels
    else:
        for key in LABEL_DEFAULTS:
            values[key], sources[key] = None, "not applicable"
    return {**values, "from": sources}


def with_frame_erosion(
    point: Mapping[str, Any], segmenter: Segmenter, frame_width: int
) -> dict[str, Any]:
    """`point` (`effective_operating_point`) with `goal_erode_frame_px`: the erosion the exploit
    module runs with on frames `frame_width` pixels wide. An erosion recorded in a learned
    segmenter's checkpoint counts the segmenter's own pixels (its `input_hw`, where the point
    was chosen: a mask's outline is wrong by about as many of them at any camera, because the
    network's labels are resized to the frame), so it scales with the frame's width over the
    segmenter's, rounded (3 px of a 128-pixel-wide network are 15 px of a 640x480 frame); one
    given as an option, or a default, is the module's own (`ExploitConfig.goal_erode_px`: frame
    pixels) and stays as it is."""
    from xgx.perception.segmenter import LearnedSegmenter

    erode = int(point["goal_erode_px"])
    if point["from"]["goal_erode_px"] == "checkpoint" and isinstance(segmenter, LearnedSegmenter):
        erode = int(math.floor(erode * frame_width / segmenter.input_hw[1] + 0.5))
    return {**point, "goal_erode_frame_px": erode}
