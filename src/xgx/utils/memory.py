"""glibc's allocator told to keep large blocks in the heap, for every `xgx` process.

By default glibc serves a block above its mmap threshold (128 KiB, raised as such blocks are
freed) with a fresh `mmap`, and gives the heap's free top back to the system above its trim
threshold. Our hot loops allocate and free the same large tensors and arrays every step (a
640x480 frame's float copies, a minibatch's activations), so every step page-faults its memory
back in: ~2,800 minor faults per policy step at 640x480, 13 ms of a step that needs 2 ms
without them (measured on this project's 2-core VM, `results/objectnav/malloc/`). With both
thresholds raised, the blocks are reused from the heap. Numbers are unchanged (only where
memory comes from changes); the cost is that up to `TRIM_THRESHOLD` of freed memory stays
with each process.

`keep_large_allocations()` (called by `xgx.cli.main`) applies `MMAP_THRESHOLD` and
`TRIM_THRESHOLD` to this process with `mallopt`, and sets glibc's environment variables of
the same meaning so that child processes (`--jobs` workers, torchrun's, vector env workers)
start with them. A value already in the environment is the user's and is kept (glibc applied
it at start-up); `XGX_SYSTEM_MALLOC=1` leaves the allocator alone. On a system without glibc
it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

MMAP_THRESHOLD = 32 * 1024 * 1024
"""bytes: blocks up to this size come from the heap (glibc's largest allowed value on 64-bit)"""
TRIM_THRESHOLD = 128 * 1024 * 1024
"""bytes of free heap top a process keeps before giving memory back to the system"""

ENV = {"MALLOC_MMAP_THRESHOLD_": MMAP_THRESHOLD, "MALLOC_TRIM_THRESHOLD_": TRIM_THRESHOLD}
"""glibc's tunables of the same settings, read by each process at start-up"""
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
"""`mallopt` parameter numbers (malloc.h)"""


def keep_large_allocations() -> bool:
    """Apply the thresholds to this process and its future children (see the module
    docstring); True where glibc took them."""
    if os.environ.get("XGX_SYSTEM_MALLOC", "") not in ("", "0") or not sys.platform.startswith(
        "linux"
    ):
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):  # not glibc
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    ok = True
    for (var, default), param in zip(
        ENV.items(), (M_MMAP_THRESHOLD, M_TRIM_THRESHOLD), strict=True
    ):
        if var in os.environ:  # the user's, applied by glibc at start-up
            continue
        os.environ[var] = str(default)
        ok = bool(mallopt(param, default)) and ok
    return ok
