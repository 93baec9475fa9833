"""Coverage paradigms (paper Section 3): ``area-coverage``, ``smooth-coverage``,
``objects-coverage`` and ``landmarks-coverage``.

All four read only the :class:`~core.types.Transition` the env builds each step: the agent map's
seen area before and after the step, the observation counts n_i of the cells seen in this frame,
and the cumulative numbers of objects / landmarks visited.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np

from core.interfaces import Reward
from core.options import Opt, reward_scale_by_profile
from core.profiles import DEFAULT_PROFILE
from core.types import EpisodeContext, Transition
from explore_plugins.paradigms.scales import check_scale, scale_for


class _ScaledReward(Reward):
    """Holds the ``scale`` option and resolves it per episode from the map profile."""

    def __init__(
        self,
        *,
        scale: Annotated[
            float | None, Opt("reward scale; null: the paper's for the profile", ge=0, profile=reward_scale_by_profile)
        ] = None,
    ) -> None:
        check_scale(reward_id=self.id, scale=scale)
        self._override = scale
        self.scale = scale_for(reward_id=self.id, profile=DEFAULT_PROFILE, override=scale)

    def reset(self, *, context: EpisodeContext) -> None:
        self.scale = scale_for(reward_id=self.id, profile=context.map_profile, override=self._override)


class AreaCoverageReward(_ScaledReward):
    """r = scale * (A_t - A_{t-1}), the m^2 of map newly seen in this step."""

    id = "area-coverage"
    description = "Increase of the agent map's seen area (m^2)."

    def __call__(self, *, transition: Transition) -> float:
        return self.scale * float(transition.seen_area_after - transition.seen_area_before)


class SmoothCoverageReward(_ScaledReward):
    """r = scale * mean over the cells seen in this frame of 1/sqrt(n_i) (0 when none was seen)."""

    id = "smooth-coverage"
    description = "Mean of 1/sqrt(n_i) over the map cells seen in this frame."

    def __call__(self, *, transition: Transition) -> float:
        counts = np.asarray(transition.frame_cell_counts)
        if counts.size == 0:
            return 0.0
        # The env's counts are >= 1 (after the increment); a hand-built transition's may not be.
        if np.minimum.reduce(counts) <= 0:
            counts = counts[counts > 0]
            if counts.size == 0:
                return 0.0
        # np.mean's own arithmetic (pairwise sum, then one division) without its Python overhead:
        # the same float, bit for bit; sqrt of the integer counts is taken in float64.
        inv = 1.0 / np.sqrt(counts.astype(np.float64, copy=False))
        return self.scale * float(np.add.reduce(inv) / inv.size)


class _IncreaseReward(_ScaledReward):
    """r = scale * increase of a cumulative count since the previous step of the episode."""

    field: str

    def __init__(
        self,
        *,
        scale: Annotated[
            float | None, Opt("reward scale; null: the paper's for the profile", ge=0, profile=reward_scale_by_profile)
        ] = None,
    ) -> None:
        super().__init__(scale=scale)
        self._previous = 0

    def reset(self, *, context: EpisodeContext) -> None:
        super().reset(context=context)
        self._previous = 0

    def __call__(self, *, transition: Transition) -> float:
        current = int(getattr(transition, self.field))
        gained = max(current - self._previous, 0)  # a count never falls; guard against reordering
        self._previous = max(current, self._previous)
        return self.scale * float(gained)


class ObjectsCoverageReward(_IncreaseReward):
    id = "objects-coverage"
    description = "Increase in the number of objects visited (paper Section 4.2 rules)."
    field = "objects_visited"


class LandmarksCoverageReward(_IncreaseReward):
    id = "landmarks-coverage"
    description = "Increase in the number of landmark views visited."
    field = "landmarks_visited"
