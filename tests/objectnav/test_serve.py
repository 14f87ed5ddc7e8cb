"""`xgx serve` (issue 19, item 4): a client in this process drives a server process through whole
simulator episodes and gets the actions of the in-process agent `xgx eval` runs (same
checkpoint, seed and episode index); bad messages get an error reply and the server serves on."""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest
import torch

from xgx.agents.registry import make_agent
from xgx.envs.objectnav.env import ObjectNavEnv
from xgx.eval.objectnav import run_episode
from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.runtime.client import NavigatorClient, ServerError
from xgx.runtime.navigator import ROBOT_MODULE
from xgx.runtime.wire import pack_array
from xgx.task.spec import CATEGORIES, STOP

SEED = 3
CAMERA = "64x64"
EXAMPLE = Path(__file__).parents[2] / "examples" / "serve_client.py"


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny random policy that may not STOP (stop_owner=exploit): an episode ends at the exploit
    module's STOP or the step limit, so it runs long enough to see both phases."""
    pcfg = PolicyConfig(image_hw=(32, 32), hidden_size=16)
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("serve") / "policy.pt"
    state = {
        "model": build_objectnav_policy(pcfg).state_dict(),
        "policy_config": asdict(pcfg),
        "stop_owner": "exploit",
    }
    torch.save(state, path)
    return path


@pytest.fixture(scope="module")
def server(checkpoint: Path) -> Iterator[tuple[str, subprocess.Popen[str]]]:
    cmd = [sys.executable, "-m", "xgx.cli", "serve", "--checkpoint", str(checkpoint)]
    cmd += ["--camera", CAMERA, "--seed", str(SEED), "--bind", "tcp://127.0.0.1:*"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()  # blocks until the server listens (or exits)
    assert line.startswith("xgx serve: listening on tcp://"), (line, proc.stderr)
    yield line.split()[-1], proc
    if proc.poll() is None:
        proc.kill()
    proc.wait(10)


@pytest.fixture
def client(server: tuple[str, subprocess.Popen[str]]) -> Iterator[NavigatorClient]:
    with NavigatorClient(server[0], timeout_s=60) as c:
        yield c


class Recorder:
    """An agent that records its actions and phases (for the in-process reference)."""

    def __init__(self, agent: Any) -> None:
        self.agent = agent
        self.actions: list[int] = []

    def seed_episode(self, index: int) -> None:
        self.agent.seed_episode(index)

    def reset(self) -> None:
        self.agent.reset()
        self.actions = []

    def act(self, obs: dict[str, np.ndarray]) -> int:
        self.actions.append(self.agent.act(obs))
        return self.actions[-1]


def served_episode(env: ObjectNavEnv, client: NavigatorClient, index: int) -> list[dict[str, Any]]:
    obs, _ = env.reset(options={"episode_index": index})
    assert env.episode is not None
    assert client.reset(env.episode.object_category, episode_index=index) == index
    replies = []
    for t in range(10_000):
        p = env.pose
        reply = client.step(
            obs["rgb"], obs["depth"], (p.x_m, p.y_m, p.yaw_rad), 0.1 * t, obs["semantic"]
        )
        replies.append(reply)
        obs, _, terminated, truncated, _ = env.step(reply["action"])
        if terminated or truncated:
            return replies
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize("index", [2, 4])
def test_served_episode_takes_the_in_process_agents_actions(
    index: int, small_dataset: str, checkpoint: Path, client: NavigatorClient
) -> None:
    """Episodes 2 and 4 of the small dataset: the explorer searches, then the exploit module
    drives to the goal it saw and stops; the waypoint is that goal, in the poses' world frame.
    The server's module has the robot's settings (`ROBOT_MODULE`), given to the agent here."""
    env = ObjectNavEnv(dataset_path=small_dataset, camera=CAMERA)
    agent = make_agent(
        "policy", env, checkpoint=str(checkpoint), exploit=True, seed=SEED, **ROBOT_MODULE
    )
    reference = Recorder(agent)
    record = run_episode(env, reference, index)  # as `xgx eval` runs it
    phases = list(agent.log.phases)
    replies = served_episode(env, client, index)
    assert [r["action"] for r in replies] == reference.actions
    assert [r["phase"] for r in replies] == phases
    assert [r["step"] for r in replies] == list(range(1, len(replies) + 1))
    assert len(replies) == record["num_steps"]
    assert {"explore", "exploit"} <= set(phases), "the episode should see both phases"
    assert replies[-1]["action"] == STOP and replies[-1]["phase"] == "exploit"
    assert env.scene is not None and env.episode is not None
    goals = [o for o in env.scene.house.objects if o.category == env.episode.object_category]
    for r in replies:
        assert (r["waypoint"] is None) == (r["phase"] != "exploit")
        if r["waypoint"] is not None:
            x, y = r["waypoint"]
            assert min(o.footprint.distance_to(x, y) for o in goals) < 0.15
    env.close()


def test_the_example_client_runs(server: tuple[str, subprocess.Popen[str]]) -> None:
    done = subprocess.run(
        [sys.executable, str(EXAMPLE), "--endpoint", server[0], "--steps", "3"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert [line.split()[0] for line in lines] == ["1", "2", "3"]
    assert all(line.split()[2] == "explore" for line in lines)


def frames(h: int = 64, w: int = 64) -> dict[str, np.ndarray]:
    return {
        "rgb": np.zeros((h, w, 3), np.uint8),
        "depth": np.full((h, w, 1), 2.0, np.float32),
        "semantic": np.full((h, w), -1, np.int32),
    }


def step_fields(**change: Any) -> dict[str, Any]:
    f = frames()
    fields = {
        "rgb": pack_array(f["rgb"]),
        "depth": pack_array(f["depth"]),
        "semantic": pack_array(f["semantic"]),
        "pose": [1.0, 2.0, 0.5],
        "time": 10.0,
    }
    fields.update(change)
    return {k: v for k, v in fields.items() if v is not None}


def bad_array(a: np.ndarray, **change: Any) -> dict[str, Any]:
    return {**pack_array(a), **change}


F = frames()
BAD_STEPS: list[tuple[dict[str, Any], str]] = [
    ({"rgb": pack_array(F["rgb"][:32])}, r"rgb of shape \(32, 64, 3\), expected \(64, 64, 3\)"),
    ({"rgb": pack_array(F["rgb"].astype(np.float32))}, "rgb of dtype float32, expected uint8"),
    ({"depth": pack_array(F["depth"].astype(np.float64))}, "depth of dtype float64"),
    ({"depth": pack_array(F["depth"] * 1000)}, "depth looks like millimetres"),
    ({"depth": bad_array(F["depth"], data=b"\0" * 10)}, "depth: 10 bytes for shape"),
    ({"depth": bad_array(F["depth"], dtype="O")}, "depth: dtype object is not a number type"),
    ({"depth": bad_array(F["depth"], dtype="nonsense")}, "depth: unknown dtype"),
    ({"depth": bad_array(F["depth"], shape=[64, -64])}, "depth: shape must be a list"),
    ({"depth": [1, 2]}, "depth must be a map with keys dtype, shape, data"),
    ({"semantic": None}, "no segmenter: give semantic"),
    ({"semantic": pack_array(F["semantic"].astype(np.float32))}, "semantic of dtype float32"),
    ({"pose": [1.0, float("nan"), 0.0]}, "pose must be finite"),
    ({"pose": [1.0, 2.0]}, r"pose must be \(x_m, y_m, yaw_rad\)"),
    ({"pose": [1.0, "a", 0.0]}, "pose must be a number"),
    ({"time": float("inf")}, "time must be finite"),
    ({"time": 9.0}, r"time 9.0 is before the last step's 10.0"),
    ({"extra": 1}, r"step: unknown field\(s\) \['extra'\]"),
    ({"pose": None}, r"step: missing field\(s\) \['pose'\]"),
]


def test_bad_messages_get_an_error_reply_and_the_server_keeps_serving(
    client: NavigatorClient, server: tuple[str, subprocess.Popen[str]]
) -> None:
    import re

    def refused(raw: bytes, pattern: str) -> None:
        reply = client.send_raw(raw)
        assert reply["ok"] is False and re.search(pattern, reply["error"]), reply
        assert "\n" not in reply["error"]

    pack = msgpack.packb
    refused(b"\xc1 not msgpack", "malformed msgpack")
    refused(pack([1, 2, 3]), "a msgpack map with 'op'")
    refused(pack({"op": "fly"}), r"unknown op 'fly'; expected one of \['close', 'info'")
    for goal in ("lamp", 6, -1, True, 1.0):
        refused(pack({"op": "reset", "goal": goal}), "unknown goal category")
    refused(pack({"op": "reset"}), r"missing field\(s\) \['goal'\]")
    refused(pack({"op": "reset", "goal": "bed", "episode_index": "x"}), "episode_index must be")
    assert client.reset("bed") >= 0
    f = frames()
    first = client.step(f["rgb"], f["depth"], (1.0, 2.0, 0.5), 10.0, f["semantic"])
    assert first["ok"] and first["step"] == 1 and first["phase"] == "explore"
    for change, pattern in BAD_STEPS:
        refused(pack({"op": "step", **step_fields(**change)}), pattern)
    # nothing changed: the next good step is step 2, and the server still answers info
    again = client.request("step", **step_fields(time=10.5))
    assert again["step"] == 2 and 0 <= again["action"] < 6
    assert client.info()["camera"]["width"] == 64 and server[1].poll() is None
    with pytest.raises(ServerError, match="unknown goal category"):
        client.reset("unicorn")


def test_navigator_call_order_invalid_depth_and_camera(checkpoint: Path) -> None:
    """A step before reset or after STOP is refused; NaN, negative and out-of-range depths are
    'invalid' (0), as the environment reports them: the step is the one of the zeroed frame. A
    Navigator needs the camera's intrinsics."""
    from xgx.runtime import Navigator, NavigatorError

    nav = Navigator(checkpoint, CAMERA, seed=SEED)
    f = frames()
    with pytest.raises(NavigatorError, match="step before reset"):
        nav.step(f["rgb"], f["depth"], (0, 0, 0), 0.0, f["semantic"])
    noisy = f["depth"].copy()
    noisy[0, :4, 0] = [np.nan, -1.0, 50.0, 0.05]
    clean = f["depth"].copy()
    clean[0, :4, 0] = 0.0
    out = []
    for depth in (noisy, clean):
        nav.reset("chair", episode_index=7)
        out.append(
            [nav.step(f["rgb"], depth, (0, 0, t), t, f["semantic"]).action for t in range(5)]
        )
    assert out[0] == out[1]
    nav._stopped = True  # as after a STOP (the tiny policy never stops, stop_owner=exploit)
    with pytest.raises(NavigatorError, match="ended with STOP at step 5; reset first"):
        nav.step(f["rgb"], clean, (0, 0, 0), 9.0, f["semantic"])
    with pytest.raises(TypeError, match="camera must be a Camera"):
        Navigator(checkpoint, None)  # type: ignore[arg-type]
    assert math.isclose(nav.camera.hfov_rad, math.radians(79.0))
    assert CATEGORIES[nav.goal or 0] == "chair"


def test_a_bad_endpoint_is_a_one_line_error(checkpoint: Path) -> None:
    from xgx.runtime.server import main

    with pytest.raises(ValueError, match="--bind nonsense: Invalid argument"):
        main(["--checkpoint", str(checkpoint), "--camera", CAMERA, "--bind", "nonsense"])


def test_with_a_segmenter_the_goal_mask_is_its_own(checkpoint: Path) -> None:
    """The shipped segmenter gives the goal mask: a step needs no `semantic` and refuses one."""
    from xgx.runtime import Navigator, NavigatorError

    segmenter = str(Path(__file__).parents[2] / "results/objectnav/segmenter_rednet_lite_128.pt")
    nav = Navigator(checkpoint, CAMERA, segmenter, seed=SEED)
    f = frames()
    nav.reset("sofa")
    assert nav.step(f["rgb"], f["depth"], (0, 0, 0), 0.0).phase == "explore"
    with pytest.raises(NavigatorError, match=f"segments with {segmenter}: do not give semantic"):
        nav.step(f["rgb"], f["depth"], (0, 0, 0), 1.0, f["semantic"])


def test_the_robot_module_settings_are_the_navigators_defaults(checkpoint: Path) -> None:
    """The Navigator (and so `xgx serve`) runs the exploit module with `ROBOT_MODULE`'s settings;
    None gives the module's own defaults, the simulator benchmark's."""
    from xgx.exploit.module import ExploitConfig
    from xgx.runtime import Navigator
    from xgx.runtime.server import ServeConfig

    cfg = Navigator(checkpoint, CAMERA, seed=SEED).agent.exploit.cfg
    assert (cfg.goal_erode_px, cfg.axes_chord_samples) == (1, 8) == tuple(ROBOT_MODULE.values())
    serve = ServeConfig()
    assert (serve.goal_erode_px, serve.goal_erode_min_px, serve.axes_chord_samples) == (None, 1, 8)
    exact = Navigator(checkpoint, CAMERA, goal_erode_px=3).agent.exploit.cfg
    assert exact.goal_erode_px == 3  # above the floor: as given
    # with the shipped segmenter the erosion of its operating point (3 of its 128-pixel-wide
    # input), scaled to the camera, where it is above the floor
    segmenter = str(Path(__file__).parents[2] / "results/objectnav/segmenter_rednet_lite_128.pt")
    for camera, erode in [("640x480", 15), ("128", 3), ("32x32", 1)]:
        nav = Navigator(checkpoint, camera, segmenter)
        assert nav.agent.exploit.cfg.goal_erode_px == erode, camera
        assert nav.agent.operating_point["goal_erode_frame_px"] == erode
    sim = Navigator(
        checkpoint, CAMERA, goal_erode_px=None, goal_erode_min_px=None, axes_chord_samples=None
    ).agent
    default = ExploitConfig()
    assert sim.exploit.cfg.goal_erode_px == default.goal_erode_px == 0
    assert sim.exploit.cfg.axes_chord_samples == default.axes_chord_samples == 1
