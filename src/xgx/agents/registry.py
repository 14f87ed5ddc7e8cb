"""Agents for `xgx eval --agent NAME`: a name -> factory table, imported lazily.

An agent is any object with `reset()` (called at each episode start) and `act(obs) -> int`
(a Habitat action id). A factory receives the environment, so privileged agents (experts,
oracles) can read its state (`env.unwrapped.grid`, `.goal_field`, `.pose`), and the options
given as `--agent-option KEY=VALUE`, typed by the factory's annotations (a factory that takes
`**options` declares theirs with `xgx.utils.options.declares_options`): text is coerced by that
type, an unknown key or a bad value is refused with what is allowed (`xgx.utils.options`). To
add an agent, add one line to `AGENTS`: `"name": "module.path:factory"`; the module is imported
only when that agent is used. An agent of your own needs no line: `--agent module.path:factory`
imports it from wherever Python finds the module (the current directory, PYTHONPATH).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from typing import Any, Protocol

import numpy as np

from xgx.utils.options import option_types, split_items, typed_options
from xgx.utils.seeding import episode_seed


class Agent(Protocol):
    def reset(self) -> None: ...

    def act(self, obs: dict[str, np.ndarray]) -> int: ...


AGENTS: dict[str, str] = {
    "shortest_path": "xgx.agents.shortest_path:ShortestPathAgent",
    "random": "xgx.agents.registry:RandomAgent",
    "forward": "xgx.agents.registry:ForwardAgent",
    "exploit_lastmile_learned": "xgx.agents.composite:exploit_lastmile_learned",
    "exploit_lastmile": "xgx.agents.composite:exploit_lastmile",
    "frontier": "xgx.agents.frontier:frontier_expert",
    "frontier_room_prior": "xgx.agents.room_prior:frontier_room_prior",
    "frontier_object_prior": "xgx.agents.object_prior:frontier_object_prior",
    "policy": "xgx.agents.policy_agent:policy_agent",
}


class RandomAgent:
    """Uniform over move/turn/look actions, STOP with probability `p_stop` (a floor baseline)."""

    def __init__(self, env: Any, seed: int = 0, p_stop: float = 0.01) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.p_stop = float(p_stop)

    def seed_episode(self, episode_index: int) -> None:
        """Draw episode `episode_index` from its own stream (`xgx.utils.seeding`)."""
        self.rng = np.random.default_rng(episode_seed(self.seed, episode_index))

    def reset(self) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> int:
        if self.rng.random() < self.p_stop:
            return 0
        return int(self.rng.integers(1, 6))


class ForwardAgent:
    """Always moves forward (a sanity baseline: never succeeds on purpose)."""

    def __init__(self, env: Any) -> None:
        pass

    def reset(self) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray]) -> int:
        return 1


def factory(name: str) -> Callable[..., Agent]:
    """The factory registered as `name`, or named by `name` itself (`module.path:factory`);
    imports its module. ValueError (one line) for an unknown name or what cannot be imported."""
    spec = AGENTS.get(name)
    if spec is None:
        if ":" not in name:
            raise ValueError(
                f"unknown agent {name!r}; registered: {sorted(AGENTS)} "
                "(or your own as module.path:factory)"
            )
        spec = name
    module_name, attr = spec.split(":", 1)
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"agent {name!r}: cannot import {module_name} ({exc})") from exc
    found: Callable[..., Agent] | None = getattr(module, attr, None)
    if not callable(found):
        raise ValueError(f"agent {name!r}: {module_name} has no factory {attr!r}")
    return found


def agent_options(name: str, items: Iterable[str]) -> dict[str, Any]:
    """`--agent-option KEY=VALUE ...` of agent `name`, each value typed by its factory."""
    return typed_options(split_items(items, "agent option"), option_types(factory(name)), name)


def make_agent(name: str, env: Any, **options: Any) -> Agent:
    """Build agent `name` for `env`; `options` (text or objects, checked and coerced by the
    factory's declared types) go to its factory."""
    build = factory(name)
    return build(env, **typed_options(options, option_types(build), name))
