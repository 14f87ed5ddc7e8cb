"""A robot computer's side of `xgx serve`, with stand-ins for the camera, SLAM and controller.

Run a server (`xgx serve --camera 640x480 --bind tcp://0.0.0.0:5555`), then
`python examples/serve_client.py --endpoint tcp://SERVER:5555 --goal chair --steps 20`.
Replace `read_frames` with the camera driver (RGB uint8, depth float32 metres aligned to it, at
the server's resolution), `read_pose` with SLAM / odometry (x, y, yaw in the map frame), and
`execute` with the low-level controller. The stand-ins: a blank room 3 m deep, no goal in view,
and a pose moved by each action as the simulator would. Needs numpy, pyzmq and msgpack only.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from xgx.runtime.client import NavigatorClient


def read_frames(camera: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h, w = camera["height"], camera["width"]
    rgb = np.full((h, w, 3), 128, np.uint8)
    depth = np.full((h, w, 1), 3.0, np.float32)
    semantic = np.full((h, w), -1, np.int32)  # no goal pixels (without a server-side segmenter)
    return rgb, depth, semantic


def execute(pose: list[float], reply: dict, motion: dict) -> None:
    """Dead-reckon the discrete action (a real robot would drive it, e.g. with MPC)."""
    name = reply["action_name"]
    if name == "move_forward":
        pose[0] += motion["forward_m"] * math.cos(pose[2])
        pose[1] += motion["forward_m"] * math.sin(pose[2])
    elif name in ("turn_left", "turn_right"):
        pose[2] += motion["turn_rad"] * (1 if name == "turn_left" else -1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--endpoint", default="tcp://127.0.0.1:5555")
    parser.add_argument("--goal", default="chair")
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    with NavigatorClient(args.endpoint) as nav:
        info = nav.info()
        nav.reset(args.goal)
        pose = [0.0, 0.0, 0.0]
        for _ in range(args.steps):
            rgb, depth, semantic = read_frames(info["camera"])
            send = semantic if info["needs_semantic"] else None
            reply = nav.step(rgb, depth, tuple(pose), time.monotonic(), send)
            print(reply["step"], reply["action_name"], reply["phase"], reply["waypoint"])
            if reply["action_name"] == "stop":
                break
            execute(pose, reply, info["motion"])


if __name__ == "__main__":
    main()
