"""Fixtures shared by every test folder."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest

Poll = Callable[[Callable[[], bool], float], bool]


def _wait_until(condition: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return False


@pytest.fixture
def wait_until() -> Poll:
    """`wait_until(condition, timeout_s)`: poll `condition` every 50 ms for up to `timeout_s`
    seconds; whether it became true (for processes and signals that act asynchronously)."""
    return _wait_until
