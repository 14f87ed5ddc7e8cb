"""The last-mile agent with a learned (or external) segmenter instead of simulator labels.

`exploit_lastmile_learned` is registered as `--agent exploit_lastmile_learned` in
`xgx.agents.registry`: the last-mile agent of the exploitation issue (`exploit_lastmile`: a
turning explorer + the phase switch + the exploit module) whose goal mask comes from
`segmenter.predict(rgb, depth)`. Options: `checkpoint=PATH.pt` (the learned segmenter) or
`segmenter=module:factory` (an external one, see `external`), `threshold` (confidence),
`min_component_pixels` (drop smaller regions of the learned mask), and every
option of `exploit_lastmile`. The agent lives here rather than in `xgx.agents` only because this
issue owns this folder; it adds no logic of its own.
"""

from __future__ import annotations

from typing import Any

from xgx.perception.external import load_segmenter
from xgx.perception.segmenter import Segmenter


def with_segmenter(agent: Any, segmenter: Segmenter) -> Any:
    """Give a `CompositeAgent` its goal mask from `segmenter` (returns the agent)."""
    agent.segmenter = segmenter
    return agent


def exploit_lastmile_learned(
    env: Any,
    checkpoint: str | None = None,
    segmenter: str | None = None,
    threshold: float = 0.5,
    min_component_pixels: int = 0,
    **options: Any,
) -> Any:
    from xgx.agents.composite import exploit_lastmile

    if (checkpoint is None) == (segmenter is None):
        raise ValueError("exploit_lastmile_learned: give exactly one of checkpoint= or segmenter=")
    spec = checkpoint if checkpoint is not None else str(segmenter)
    return with_segmenter(
        exploit_lastmile(env, **options), load_segmenter(spec, threshold, min_component_pixels)
    )
