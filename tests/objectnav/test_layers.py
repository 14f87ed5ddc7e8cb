"""The package's structure: the simulator-free core imports without simulator or torch, and the
task contract is the one place its vocabulary lives."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

BLOCKED = ("torch", "gymnasium", "mujoco", "minigrid", "tensorboard")
SIMULATORS = ("gymnasium", "mujoco", "minigrid")


def _import_with_blocked(
    module: str, blocked: tuple[str, ...] = BLOCKED
) -> subprocess.CompletedProcess[str]:
    """Import `module` in a fresh interpreter where importing any of `blocked` raises."""
    code = textwrap.dedent(
        f"""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in {blocked!r}:
                    raise ImportError(f"blocked: {{name}}")
                return None
        sys.meta_path.insert(0, Block())
        import {module}
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in {blocked!r})
        assert not loaded, loaded
        print("ok")
        """
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


@pytest.mark.parametrize(
    "module",
    [
        "xgx.exploit.module",
        "xgx.exploit.switch",
        "xgx.exploit.planner",
        "xgx.exploit.extent",
        "xgx.task",
        "xgx.task.metrics",
        "xgx.task.camera",
    ],
)
def test_imports_without_simulator_or_torch(module: str) -> None:
    done = _import_with_blocked(module)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr


@pytest.mark.parametrize(
    ("module", "blocked"),
    [
        ("xgx.runtime.navigator", SIMULATORS),
        ("xgx.runtime.server", SIMULATORS),
        ("xgx.runtime.client", BLOCKED),  # the robot computer's side: no torch either
    ],
)
def test_the_robot_runtime_imports_without_simulator(module: str, blocked: tuple[str, ...]) -> None:
    done = _import_with_blocked(module, blocked)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr


def test_the_blocker_blocks() -> None:
    """The check above can fail: a module that needs torch does not import."""
    done = _import_with_blocked("xgx.policy.actor_critic")
    assert done.returncode != 0 and "blocked: torch" in done.stderr


def test_task_spec_reaches_the_exploit_module(small_dataset: str) -> None:
    """The planner moves the way the environment does: a changed motion in the env's TaskSpec
    reaches the composite agent's exploit module."""
    import dataclasses
    import math

    from xgx.agents.composite import exploit_lastmile
    from xgx.envs.objectnav.env import ObjectNavEnv
    from xgx.task.spec import Motion, TaskSpec

    env = ObjectNavEnv(dataset_path=small_dataset, camera="128")
    assert isinstance(env.task, TaskSpec)
    env.task = dataclasses.replace(
        env.task, motion=Motion(forward_m=0.2, turn_rad=math.radians(15.0)), agent_radius_m=0.2
    )
    planner = exploit_lastmile(env).exploit.cfg.planner
    assert (planner.step_m, planner.turn_rad, planner.agent_radius_m) == (
        0.2,
        math.radians(15.0),
        0.2,
    )
    env.close()
