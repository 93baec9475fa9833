"""Per-view object bounding boxes of graph scenes and the AVD object-visitation rule.

Every cached view stores the boxes of the object instances it shows: from the instance masks for
scenes built from another backend, from ``annotations.json`` for AVD scenes. A box row is
``(instance_id, x1, y1, x2, y2, distance_m)`` in pixels of the cached image (``x2``/``y2``
exclusive) and the median valid depth of the object's pixels (mask for built scenes, the box for
AVD) as its distance. The AVD rule (paper, Appendix B; implemented in :mod:`core.visitation`) marks an object *visited* in a
view when its box area, rescaled to an 84x84 image, exceeds 70 px^2 **and** its distance is below
1.5 m (the published codebase used OR, a ref-defect not repeated here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The rule itself lives in core (one implementation: the env applies it on any avd-like scene).
from core.visitation import BOX_COLUMNS, MIN_BOX_AREA_PX_84, boxes_from_instances
from core.visitation import MAX_BOX_DISTANCE_M as MAX_OBJECT_DISTANCE_M
from core.visitation import box_visited_mask as visited_mask


@dataclass(frozen=True)
class ObjectBox:
    """One visible object instance in one view (pixels of the cached image, metres)."""

    instance_id: int
    box: tuple[int, int, int, int]  # x1, y1, x2, y2 (x2, y2 exclusive)
    area_px_84: float
    distance_m: float

    @property
    def visited(self) -> bool:
        """The AVD rule: large enough **and** close enough."""
        return self.area_px_84 > MIN_BOX_AREA_PX_84 and self.distance_m < MAX_OBJECT_DISTANCE_M


def box_rows_to_objects(*, rows: np.ndarray, width: int, height: int) -> list[ObjectBox]:
    """Typed boxes from stored rows; areas are rescaled to an 84x84 image."""
    scale = (84.0 * 84.0) / float(width * height)
    out = []
    for inst, x1, y1, x2, y2, dist in rows:
        area = max(0.0, x2 - x1) * max(0.0, y2 - y1) * scale
        out.append(ObjectBox(int(inst), (int(x1), int(y1), int(x2), int(y2)), float(area), float(dist)))
    return out


__all__ = [
    "BOX_COLUMNS",
    "MAX_OBJECT_DISTANCE_M",
    "MIN_BOX_AREA_PX_84",
    "ObjectBox",
    "box_rows_to_objects",
    "boxes_from_instances",
    "visited_mask",
]
