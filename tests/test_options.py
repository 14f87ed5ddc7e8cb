"""Typed agent options (xgx.utils.options) and the closed sets of choices of the configs."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any, Literal

import pytest

from xgx.agents.composite import exploit_lastmile
from xgx.agents.registry import AGENTS, agent_options, factory, make_agent
from xgx.exploit.camera import PinholeCamera
from xgx.exploit.module import ExploitConfig, exploit_config
from xgx.exploit.planner import PlannerConfig
from xgx.exploit.switch import SwitchConfig
from xgx.task.camera import Camera, camera_preset
from xgx.task.spec import Motion, TaskSpec
from xgx.utils.options import OptionError, coerce, option_types, parse_bool, split_items


def fake_env() -> Any:
    """What the composite agents read of an environment: its camera and task."""
    camera = SimpleNamespace(width=64, height=48, hfov_rad=1.38, height_m=0.88, tilt_rad=0.0)
    task = TaskSpec(motion=Motion(tilt_step_rad=0.52, max_tilt_rad=0.52))
    return SimpleNamespace(unwrapped=SimpleNamespace(camera=camera, task=task))


@pytest.mark.parametrize("word", ["true", "True", "TRUE", "yes", "YES", "on", "On", "1"])
def test_true_words_in_any_case(word: str) -> None:
    assert parse_bool(word) is True


@pytest.mark.parametrize("word", ["false", "False", "FALSE", "no", "NO", "off", "OFF", "0"])
def test_false_words_in_any_case(word: str) -> None:
    assert parse_bool(word) is False


def test_exploit_false_in_any_spelling_turns_the_module_off() -> None:
    """`exploit=False` used to turn the module ON (only lower-case 'false' was false)."""
    from xgx.agents.policy_agent import PolicyExplorer
    from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy

    policy = build_objectnav_policy(PolicyConfig(image_hw=(16, 16), hidden_size=8, embed_dim=4))
    for word in ("False", "FALSE", "false", "no", "0", "off"):
        assert agent_options("policy", [f"exploit={word}"]) == {"exploit": False}
        agent = make_agent("policy", fake_env(), policy=policy, exploit=word)
        assert type(agent) is PolicyExplorer, word  # no exploit module
    for word in ("True", "yes", "1"):
        agent = make_agent("policy", fake_env(), policy=policy, exploit=word)
        assert hasattr(agent, "exploit"), word  # the composite agent
    with pytest.raises(OptionError, match=r"'exploit': 'maybe' is not a boolean.*yes/no"):
        agent_options("policy", ["exploit=maybe"])
    with pytest.raises(OptionError, match="not a boolean"):
        make_agent("policy", fake_env(), policy=policy, exploit="maybe")


def test_unknown_option_is_refused_by_name_with_the_known_ones() -> None:
    with pytest.raises(OptionError, match=r"unknown option 'stop_measur'; known options: .*"):
        agent_options("exploit_lastmile", ["stop_measur=box"])
    with pytest.raises(
        OptionError,
        match=r"'exploi'.*checkpoint, confirm_frames, confirm_probability, convert_stop, delta_m, "
        r"deterministic, device, exploit",
    ):
        agent_options("policy", ["exploi=true"])
    with pytest.raises(OptionError, match="unknown option 'p_stopp'"):
        make_agent("random", None, p_stopp=0.1)
    # planner fields the environment's task sets are not options (they were silently replaced)
    with pytest.raises(OptionError, match="unknown option 'step_m'"):
        exploit_lastmile(fake_env(), step_m=0.5)


def test_values_are_coerced_by_the_declared_type() -> None:
    assert agent_options("random", ["p_stop=0.2", "seed=3"]) == {"p_stop": 0.2, "seed": 3}
    assert agent_options("policy", ["checkpoint=None", "threshold=1"]) == {
        "checkpoint": None,
        "threshold": 1.0,
    }
    assert agent_options("policy", ["checkpoint=a/b.pt"]) == {"checkpoint": "a/b.pt"}
    with pytest.raises(OptionError, match=r"'seed': '1\.5' is not int"):
        agent_options("random", ["seed=1.5"])
    with pytest.raises(OptionError, match="'p_stop': 'often' is not float"):
        agent_options("random", ["p_stop=often"])
    with pytest.raises(OptionError, match="cannot be given as text"):
        agent_options("policy", ["policy=net.pt"])
    assert coerce("x", 3, float) == 3.0 and coerce("x", True, bool) is True
    with pytest.raises(OptionError):
        coerce("x", True, int)  # a bool is not a count
    with pytest.raises(OptionError):
        coerce("x", 1.5, int)  # was int(1.5) == 1, silently
    assert coerce("x", "b", Literal["a", "b"]) == "b"


def test_malformed_and_repeated_items_are_refused() -> None:
    with pytest.raises(OptionError, match="not KEY=VALUE"):
        split_items(["exploit"])
    with pytest.raises(OptionError, match="'seed' given twice"):
        agent_options("random", ["seed=1", "seed=2"])


def test_every_registered_agent_declares_typed_options() -> None:
    for name in AGENTS:
        types = option_types(factory(name))
        assert Any not in types.values(), (name, types)
    lastmile = option_types(factory("exploit_lastmile"))
    assert lastmile["stop_measure"] == Literal["box", "point"]
    assert lastmile["distance"] == Literal["z", "range"]
    assert lastmile["exploit_rules"] == Literal["default", "clear_line", "range", "paper"]
    assert (
        option_types(factory("frontier"))["exploit_rules"]
        == Literal["default", "clear_line", "range", "paper"]
    )


def test_lastmile_options_from_text_equal_options_from_code() -> None:
    text = {
        "stop_measure": "point",
        "min_goal_pixels": "3",
        "delta_m": "3",
        "forward_cone_rad": "0.5",
        "stop_distances": "fixed",
        "exploit_rules": "paper",
    }
    code = {**text, "min_goal_pixels": 3, "delta_m": 3.0, "forward_cone_rad": 0.5}
    a, b = exploit_lastmile(fake_env(), **text), exploit_lastmile(fake_env(), **code)
    assert a.exploit.cfg == b.exploit.cfg and a.switch.cfg == b.switch.cfg
    assert a.switch.cfg == SwitchConfig(delta_m=3.0, min_goal_pixels=3)
    assert a.exploit.cfg.planner.forward_cone_rad == 0.5
    assert a.exploit.cfg.stop_distance_by_category_m == {}
    assert exploit_lastmile(fake_env()).exploit.cfg == ExploitConfig()


def test_closed_sets_are_checked_when_a_config_is_built() -> None:
    with pytest.raises(ValueError, match=r"stop_measure must be one of 'box', 'point'; got 'boxx'"):
        ExploitConfig(stop_measure="boxx")  # type: ignore[arg-type]
    with pytest.raises(OptionError, match=r"'stop_measure' must be one of 'box', 'point'"):
        agent_options("exploit_lastmile", ["stop_measure=boxx"])
    with pytest.raises(ValueError, match=r"distance must be one of 'z', 'range'; got 'euclid'"):
        SwitchConfig(distance="euclid")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"exploit rules must be one of 'default', 'clear_line'"):
        exploit_config("fastest")
    with pytest.raises(OptionError, match=r"'exploit_rules' must be one of 'default', 'clear_l"):
        agent_options("frontier", ["exploit_rules=papr"])
    assert ExploitConfig().stop_measure == "box" and SwitchConfig().distance == "z"
    assert PlannerConfig() == exploit_config().planner


def test_policy_presets_are_a_closed_set() -> None:
    from xgx.policy.objectnav_net import PRESETS, PolicyPreset, policy_preset
    from xgx.utils.options import choices_of

    assert tuple(PRESETS) == choices_of(PolicyPreset)
    assert policy_preset("cpu") == PRESETS["cpu"]()
    with pytest.raises(ValueError, match=r"policy preset must be one of 'paper', 'cpu'; got 'gpu'"):
        policy_preset("gpu")


def test_cameras_refuse_non_positive_sizes_and_fields_of_view() -> None:
    assert camera_preset("320x240").width == 320  # WxH stays
    for name in ("0x0", "0x240", "320x0"):
        with pytest.raises(ValueError, match="width and height must be positive"):
            camera_preset(name)
    with pytest.raises(ValueError, match="unknown camera preset"):
        camera_preset("1x2x3")
    with pytest.raises(ValueError, match="width and height must be positive"):
        PinholeCamera(64, -1, 1.38, 0.88)
    for hfov in (0.0, -1.0, math.pi):
        with pytest.raises(ValueError, match="hfov_rad must lie in"):
            PinholeCamera(64, 48, hfov, 0.88)
    with pytest.raises(ValueError, match="hfov_rad"):
        Camera(hfov_rad=0.0)
