"""A client of `xgx serve` for the robot computer: pyzmq (REQ) + msgpack, no torch, no simulator.

    from xgx.runtime.client import NavigatorClient

    with NavigatorClient("tcp://robot-brain:5555") as nav:
        camera = nav.info()["camera"]          # the frames the server expects
        nav.reset("chair")
        while True:
            reply = nav.step(rgb, depth_m, (x_m, y_m, yaw_rad), time_s, semantic)
            ...                                # reply["action"], ["phase"], ["waypoint"]
            if reply["action_name"] == "stop":
                break

Arrays and frames as `xgx.runtime.navigator` (uint8 RGB, float32 depth in metres, world-frame
pose); a refused request raises `ServerError` with the server's one-line reason, and the
connection stays usable. A reply that does not come within `timeout_s` raises TimeoutError
(the REQ socket is then rebuilt: ZeroMQ's REQ cannot send again before it receives).
"""

from __future__ import annotations

from types import TracebackType
from typing import Any

import numpy as np
import zmq

from xgx.runtime.wire import decode, encode, pack_array


class ServerError(RuntimeError):
    """The server refused a request (`error` of an `ok: false` reply)."""


class NavigatorClient:
    """Requests to an `xgx serve` at `endpoint`, one at a time."""

    def __init__(self, endpoint: str, timeout_s: float = 30.0) -> None:
        self.endpoint = endpoint
        self.timeout_ms = int(timeout_s * 1000)
        self._context: zmq.Context[zmq.Socket[bytes]] = zmq.Context.instance()
        self._socket = self._connect()

    def _connect(self) -> zmq.Socket[bytes]:
        socket: zmq.Socket[bytes] = self._context.socket(zmq.REQ)
        socket.setsockopt(zmq.LINGER, 0)
        socket.connect(self.endpoint)
        return socket

    def send_raw(self, raw: bytes) -> dict[str, Any]:
        """Send `raw` bytes as one request; the decoded reply, whatever its `ok`."""
        self._socket.send(raw)
        if not self._socket.poll(self.timeout_ms):
            self._socket.close()
            self._socket = self._connect()
            raise TimeoutError(f"no reply from {self.endpoint} in {self.timeout_ms} ms")
        return decode(self._socket.recv(), key="ok")

    def request(self, op: str, **fields: Any) -> dict[str, Any]:
        """The reply to `{"op": op, **fields}`; ServerError when it is refused."""
        reply = self.send_raw(encode({"op": op, **fields}))
        if not reply.get("ok"):
            raise ServerError(str(reply.get("error")))
        return reply

    def info(self) -> dict[str, Any]:
        return self.request("info")

    def reset(self, goal: str | int, episode_index: int | None = None) -> int:
        extra = {} if episode_index is None else {"episode_index": int(episode_index)}
        return int(self.request("reset", goal=goal, **extra)["episode_index"])

    def step(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        pose: tuple[float, float, float],
        time_s: float,
        semantic: np.ndarray | None = None,
    ) -> dict[str, Any]:
        fields: dict[str, Any] = {
            "rgb": pack_array(rgb),
            "depth": pack_array(depth),
            "pose": [float(v) for v in pose],
            "time": float(time_s),
        }
        if semantic is not None:
            fields["semantic"] = pack_array(semantic)
        return self.request("step", **fields)

    def close_server(self) -> None:
        """Ask the server to exit."""
        self.request("close")

    def close(self) -> None:
        self._socket.close()

    def __enter__(self) -> NavigatorClient:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
