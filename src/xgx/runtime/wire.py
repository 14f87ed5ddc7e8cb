"""The wire format of `xgx serve`: msgpack maps, numpy arrays as raw bytes + dtype + shape.

Shared by the server (`xgx.runtime.server`) and the client (`xgx.runtime.client`); numpy and
msgpack only, so a robot computer needs neither torch nor xgx's simulator. An array travels as
`{"dtype": "<f4", "shape": [H, W, 1], "data": <bytes>}`: `dtype` is numpy's type string (byte
order included, `np.dtype(...).str`), `data` the C-order bytes. Messages are maps with an `op`
(see docs/runtime.md for the schema of each).
"""

from __future__ import annotations

import math
from typing import Any

import msgpack
import numpy as np

PROTOCOL = 1
"""version of the message schema (`info` replies with it)"""
ARRAY_KEYS = frozenset({"dtype", "shape", "data"})
MAX_ARRAY_DIMS = 4
ARRAY_KINDS = "biuf"
"""numpy dtype kinds an array may have (no objects, strings or records)"""


class WireError(ValueError):
    """A message that cannot be decoded (malformed msgpack, not a map, a bad array)."""


def pack_array(a: np.ndarray) -> dict[str, Any]:
    a = np.ascontiguousarray(a)
    return {"dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}


def unpack_array(obj: Any, name: str) -> np.ndarray:
    """The array of a packed map (a writable copy); WireError naming `name` if it is not one."""
    if not isinstance(obj, dict) or set(obj) != ARRAY_KEYS:
        raise WireError(f"{name} must be a map with keys dtype, shape, data")
    try:
        dtype = np.dtype(obj["dtype"])
    except (TypeError, ValueError) as exc:
        raise WireError(f"{name}: unknown dtype {obj['dtype']!r}") from exc
    if dtype.kind not in ARRAY_KINDS:
        raise WireError(f"{name}: dtype {dtype} is not a number type")
    shape = obj["shape"]
    if (
        not isinstance(shape, list)
        or len(shape) > MAX_ARRAY_DIMS
        or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)
    ):
        raise WireError(f"{name}: shape must be a list of at most 4 sizes, got {shape!r}")
    data = obj["data"]
    if not isinstance(data, bytes):
        raise WireError(f"{name}: data must be bytes, got {type(data).__name__}")
    expected = math.prod(shape) * dtype.itemsize
    if len(data) != expected:
        raise WireError(f"{name}: {len(data)} bytes for shape {shape} of {dtype}, not {expected}")
    return np.frombuffer(data, dtype).reshape(shape).copy()


def encode(message: dict[str, Any]) -> bytes:
    return msgpack.packb(message, use_bin_type=True)


def decode(raw: bytes, key: str = "op") -> dict[str, Any]:
    """A message map with a text `op` (a request) or, with `key="ok"`, a reply map with `ok`;
    WireError otherwise."""
    try:
        message = msgpack.unpackb(raw, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several types for malformed input
        raise WireError(f"malformed msgpack ({type(exc).__name__}: {exc})") from exc
    kind = str if key == "op" else bool
    if not isinstance(message, dict) or not isinstance(message.get(key), kind):
        raise WireError(f"a message must be a msgpack map with {key!r} ({kind.__name__})")
    return message
