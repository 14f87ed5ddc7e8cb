"""The agent outside the simulator: `Navigator` (frames + robot pose -> action, phase, waypoint)
and `xgx serve` (the Navigator over ZeroMQ + msgpack for a robot computer, `server`, `client`,
`wire`). Imports no simulator (an import-linter contract and a test keep it so); the client
needs neither torch nor the simulator, so `xgx.runtime.Navigator` is imported on first use.
Frames and units: `xgx.runtime.navigator`, docs/runtime.md.
"""

from __future__ import annotations

from typing import Any


def __getattr__(name: str) -> Any:
    if name in ("Navigator", "NavStep", "NavigatorError"):
        from xgx.runtime import navigator

        return getattr(navigator, name)
    raise AttributeError(f"module 'xgx.runtime' has no attribute {name!r}")
