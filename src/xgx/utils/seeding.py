"""Per-episode random streams: an agent that samples draws episode k from a stream that depends
only on its seed and k, so an episode's record does not depend on which episodes ran before it
in the same process (`xgx eval --jobs N` and `--resume` give the records of one uninterrupted
`--jobs 1` run)."""

from __future__ import annotations

import numpy as np


def episode_seed(seed: int, episode_index: int) -> int:
    """A 63-bit seed for episode `episode_index` of an agent seeded with `seed` (numpy's
    SeedSequence: nearby (seed, index) pairs give unrelated streams)."""
    state = np.random.SeedSequence([int(seed), int(episode_index)]).generate_state(2, np.uint32)
    return int(state[0]) << 31 ^ int(state[1])
