"""The environment side of an XGX training step, timed in one process (JSON on stdout).

Two measurements on random episodes of the train split, as `xgx train` draws them:
- `reset_ms_*`: `ObjectNavEnv.reset` alone, `--resets` times (mean, median, 90th percentile);
- `guided_steps_per_s`: `GuidedObjectNav` (the phase switch and the exploit module's proposal
  on every observation) stepped `--steps` times with uniformly random actions, as a fresh
  policy acts (episodes of ~6 steps, so resets are counted in), with `guided_ms_*` the split
  of that time into env.step, env.reset and the wrapper's proposal.
Also: the distinct houses visited, the process's peak memory, the load average.

Only public APIs are used, so the same script times an older checkout
(`PYTHONPATH=/path/to/worktree/src`); an option it does not know there (`--scene-repeat`) is
refused by that env. The scene store (`xgx.envs.objectnav.scene`) is under
`$XGX_DATA_DIR/objectnav/scenes`: an empty `XGX_DATA_DIR` times first visits, a second run
visits of stored houses, `XGX_SCENE_CACHE=0` no store. Example (benchmarks/env_side.sh runs the
whole comparison):

    .venv/bin/python benchmarks/env_side.py --camera 64x64 --scene-repeat 4
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
from typing import Any

import numpy as np


def _ms(values: list[float]) -> dict[str, float]:
    ms = 1000 * np.asarray(values)
    return {
        "mean": round(float(ms.mean()), 3),
        "median": round(float(np.median(ms)), 3),
        "p90": round(float(np.percentile(ms, 90)), 3),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    p.add_argument("--dataset", help="episode file (default: the train split's)")
    p.add_argument("--camera", default="128", help="camera preset or WxH")
    p.add_argument("--resets", type=int, default=300, help="timed resets")
    p.add_argument("--steps", type=int, default=2000, help="timed guided steps (0: none)")
    p.add_argument("--scene-repeat", type=int, default=None, help="scene_repeat_episodes")
    p.add_argument("--exploit-camera", default=None, help="GuidedObjectNav exploit_camera")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    from xgx.agents.guided import GuidedObjectNav
    from xgx.envs.objectnav import dataset as ds
    from xgx.envs.objectnav.env import ObjectNavEnv

    path = args.dataset or str(ds.default_split("train"))
    kwargs: dict[str, Any] = {}
    if args.scene_repeat is not None:
        kwargs["scene_repeat_episodes"] = args.scene_repeat
    load = os.getloadavg()
    env = ObjectNavEnv(
        dataset_path=path,
        camera=args.camera,
        episode_order="random",
        compute_coverage=False,
        **kwargs,
    )
    env.reset(seed=args.seed)
    resets, houses = [], set()
    for _ in range(args.resets):
        t0 = time.perf_counter()
        env.reset()
        resets.append(time.perf_counter() - t0)
        assert env.episode is not None
        houses.add(env.episode.scene_seed)
    out: dict[str, Any] = {f"reset_ms_{k}": v for k, v in _ms(resets).items()}

    if args.steps:
        extra = {} if args.exploit_camera is None else {"exploit_camera": args.exploit_camera}
        guided = GuidedObjectNav(env, **extra)
        parts: dict[str, float] = {"step": 0.0, "reset": 0.0, "propose": 0.0}
        proposal = guided._with_proposal  # timed apart from the env's own step and reset

        def timed_proposal(obs: dict[str, Any]) -> dict[str, Any]:
            t = time.perf_counter()
            result = proposal(obs)
            parts["propose"] += time.perf_counter() - t
            return result

        guided._with_proposal = timed_proposal  # type: ignore[method-assign]
        rng = np.random.default_rng(args.seed)
        guided.reset(seed=args.seed + 1)
        episodes = 0
        t0 = time.perf_counter()
        for _ in range(args.steps):
            t, proposed = time.perf_counter(), parts["propose"]
            _, _, terminated, truncated, _ = guided.step(int(rng.integers(6)))
            parts["step"] += time.perf_counter() - t - (parts["propose"] - proposed)
            if terminated or truncated:
                t, proposed = time.perf_counter(), parts["propose"]
                guided.reset()
                parts["reset"] += time.perf_counter() - t - (parts["propose"] - proposed)
                episodes += 1
                assert env.episode is not None
                houses.add(env.episode.scene_seed)
        seconds = time.perf_counter() - t0
        out["guided_steps_per_s"] = round(args.steps / seconds, 1)
        out["guided_episodes"] = episodes
        out.update(
            {f"guided_ms_{k}_per_step": round(1000 * v / args.steps, 3) for k, v in parts.items()}
        )
    env.close()
    out.update(
        {
            "resets": args.resets,
            "steps": args.steps,
            "houses_visited": len(houses),
            "scene_repeat_episodes": args.scene_repeat,
            "camera": args.camera,
            "exploit_camera": args.exploit_camera,
            "dataset": path,
            "scene_store": os.environ.get("XGX_SCENE_CACHE", "1") != "0",
            "max_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            "load_average_before": [round(x, 2) for x in load],
            "load_average_after": [round(x, 2) for x in os.getloadavg()],
        }
    )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
