"""The ``novelty`` paradigm (paper Section 3.2): r = scale / sqrt(n(s_t)).

``s_t`` is the 2-D grid cell of the agent's *estimated* position, of width ``cell_width`` (default:
the profile's ``novelty_cell_m``, 0.3 m avd-like / 0.5 m mp3d-like), or, on a backend with
discrete views (``SceneBackend.has_views``), the node of ``Transition.view``. The reward computes
its cell itself; the env only passes the pose and the view. Counts include the current visit, so
the first visit to a cell earns the full scale.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Annotated

from core.errors import ConfigError
from core.options import Opt, reward_scale_by_profile
from core.profiles import DEFAULT_PROFILE, get_profile
from core.types import EpisodeContext, Transition
from explore_plugins.paradigms.coverage import _ScaledReward


class NoveltyReward(_ScaledReward):
    """Count-based novelty over a grid of the estimated position (or the graph node)."""

    id = "novelty"
    description = "1/sqrt(visit count) of the estimated position's grid cell (or graph node)."

    def __init__(
        self,
        *,
        scale: Annotated[
            float | None,
            Opt("reward scale; null: the paper's for the profile (0.1)", ge=0, profile=reward_scale_by_profile),
        ] = None,
        cell_width: Annotated[
            float | None, Opt("grid cell width in m; null: the profile's novelty cell", gt=0, profile="novelty_cell_m")
        ] = None,
    ) -> None:
        super().__init__(scale=scale)
        if cell_width is not None and not (isinstance(cell_width, (int, float)) and cell_width > 0):
            raise ConfigError(f"reward 'novelty' options.cell_width: expected metres > 0 or null, got {cell_width!r}")
        self._cell_override = cell_width
        self.cell_width = float(cell_width or get_profile(DEFAULT_PROFILE).novelty_cell_m)
        self.counts: Counter[tuple[int, int]] = Counter()

    def reset(self, *, context: EpisodeContext) -> None:
        super().reset(context=context)
        self.cell_width = float(self._cell_override or context.profile.novelty_cell_m)
        self.counts = Counter()

    def cell_of(self, transition: Transition) -> tuple[int, int]:
        if transition.view is not None:  # a view graph: the state is the node
            return (int(transition.view[0]), 0)
        pose = transition.estimated_pose
        return (math.floor(pose.y / self.cell_width), math.floor(pose.x / self.cell_width))

    def __call__(self, *, transition: Transition) -> float:
        cell = self.cell_of(transition)
        self.counts[cell] += 1
        return self.scale / math.sqrt(self.counts[cell])
