"""`xgx.utils.memory.keep_large_allocations`: glibc's thresholds applied to the process and set
for its children, a user's own values kept, `XGX_SYSTEM_MALLOC=1` leaving the allocator alone;
and large blocks freed and allocated again no longer page-fault their memory back in."""

from __future__ import annotations

import subprocess
import sys

import pytest

from xgx.utils import memory

FAULTS = """
import resource, sys
import numpy as np
from xgx.utils.memory import keep_large_allocations
if sys.argv[1] == "on":
    assert keep_large_allocations()
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
def step():  # a frame's float copies: four 5 MiB blocks alive together, then all freed
    blocks = [np.ones(5 << 17) for _ in range(4)]
    del blocks
step()
before = faults()
for _ in range(20):
    step()
print(faults() - before)
"""


def test_thresholds_set_for_children_and_the_users_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    for var in memory.ENV:  # set, then removed: the test's changes are undone either way
        monkeypatch.setenv(var, "0")
        monkeypatch.delenv(var)
    monkeypatch.setenv("XGX_SYSTEM_MALLOC", "1")
    assert not memory.keep_large_allocations()
    assert all(var not in memory.os.environ for var in memory.ENV)
    monkeypatch.delenv("XGX_SYSTEM_MALLOC")
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "12345")  # the user's
    if not sys.platform.startswith("linux"):
        pytest.skip("glibc's allocator only")
    assert memory.keep_large_allocations()
    assert memory.os.environ["MALLOC_MMAP_THRESHOLD_"] == str(memory.MMAP_THRESHOLD)
    assert memory.os.environ["MALLOC_TRIM_THRESHOLD_"] == "12345"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator only")
def test_large_blocks_are_reused_instead_of_faulted_back_in() -> None:
    def faults(mode: str) -> int:
        env = {k: v for k, v in memory.os.environ.items() if k not in memory.ENV}
        run = subprocess.run(
            [sys.executable, "-c", FAULTS, mode], env=env, capture_output=True, text=True
        )
        assert run.returncode == 0, run.stderr
        return int(run.stdout)

    # 20 steps of 20 MiB: ~40,000 page faults when much of it goes back to the system after each
    # step (glibc's default: its dynamic thresholds grow to 5 and 10 MiB here), a handful when
    # it is reused
    assert faults("off") > 20 * 1000
    assert faults("on") < 1000
