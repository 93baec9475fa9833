"""The ``novelty`` paradigm (SPEC section 3): r = scale / sqrt(n(s_t)).

``s_t`` is the 2-D grid cell (width 0.3 m avd-like / 0.5 m mp3d-like) of the agent's *estimated*
position, or on a graph backend the node the env reports in ``Transition.novelty_cell``. Counts
include the current visit, so the first visit to a cell earns the full scale.
"""

from __future__ import annotations

import math
from collections import Counter

from core.errors import ConfigError
from core.types import EpisodeContext, Transition
from explore_plugins.paradigms.coverage import _ScaledReward

CELL_WIDTHS = {"avd-like": 0.3, "mp3d-like": 0.5}


class NoveltyReward(_ScaledReward):
    """Count-based novelty over a grid of the estimated position (or the graph node)."""

    id = "novelty"
    description = "1/sqrt(visit count) of the estimated position's grid cell (or graph node)."

    def __init__(self, *, scale: float | None = None, cell_width: float | None = None) -> None:
        super().__init__(scale=scale)
        if cell_width is not None and not (isinstance(cell_width, (int, float)) and cell_width > 0):
            raise ConfigError(f"reward 'novelty' options.cell_width: expected metres > 0 or null, got {cell_width!r}")
        self._cell_override = cell_width
        self.cell_width = cell_width or CELL_WIDTHS["mp3d-like"]
        self.counts: Counter[tuple[int, int]] = Counter()

    def reset(self, *, context: EpisodeContext) -> None:
        super().reset(context=context)
        self.cell_width = self._cell_override or CELL_WIDTHS.get(context.map_profile, CELL_WIDTHS["mp3d-like"])
        self.counts = Counter()

    def cell_of(self, transition: Transition) -> tuple[int, int]:
        if transition.novelty_cell is not None:
            return tuple(int(v) for v in transition.novelty_cell)  # type: ignore[return-value]
        pose = transition.estimated_pose
        return (math.floor(pose.y / self.cell_width), math.floor(pose.x / self.cell_width))

    def __call__(self, *, transition: Transition) -> float:
        cell = self.cell_of(transition)
        self.counts[cell] += 1
        return self.scale / math.sqrt(self.counts[cell])
