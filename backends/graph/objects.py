"""Per-view object bounding boxes of graph scenes and the AVD object-visitation rule.

Every cached view stores the boxes of the object instances it shows: from the instance masks for
scenes built from another backend, from ``annotations.json`` for AVD scenes. A box row is
``(instance_id, x1, y1, x2, y2, distance_m)`` in pixels of the cached image (``x2``/``y2``
exclusive) and the median valid depth of the object's pixels (mask for built scenes, the box for
AVD) as its distance. The AVD rule (SPEC section 6, paper appendix) marks an object *visited* in a
view when its box area, rescaled to an 84x84 image, exceeds 70 px^2 **and** its distance is below
1.5 m (the published codebase used OR, a ref-defect not repeated here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

MIN_BOX_AREA_PX_84 = 70.0
"""Box area threshold in pixels of an 84x84 image (about 1% of the image)."""
MAX_OBJECT_DISTANCE_M = 1.5
"""An object counts as visited only closer than this (metres)."""
BOX_COLUMNS = ("instance_id", "x1", "y1", "x2", "y2", "distance_m")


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


def boxes_from_instances(*, semantic: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Box rows (B, 6) float64 of every non-zero instance in an instance-id image.

    Vectorised with ``scipy.ndimage``: ``find_objects`` for the extents, ``median`` over the
    instance's pixels with a valid depth reading for the distance (``inf`` when none is valid).
    """
    ids = np.unique(semantic)
    ids = ids[ids > 0]
    if ids.size == 0:
        return np.zeros((0, len(BOX_COLUMNS)), dtype=np.float64)
    # Relabel to 1..M so find_objects does not allocate one slot per possible instance id.
    dense = np.searchsorted(ids, semantic).astype(np.int32) + 1
    dense[semantic <= 0] = 0
    slices = ndimage.find_objects(dense, max_label=ids.size)
    valid_labels = np.where(depth > 0, dense, 0)
    present = np.isin(np.arange(1, ids.size + 1), valid_labels)
    med = np.full(ids.size, np.inf)
    if present.any():
        med[present] = ndimage.median(depth, labels=valid_labels, index=np.arange(1, ids.size + 1)[present])
    rows = np.empty((ids.size, len(BOX_COLUMNS)), dtype=np.float64)
    rows[:, 0] = ids
    rows[:, 1] = [s[1].start for s in slices]
    rows[:, 2] = [s[0].start for s in slices]
    rows[:, 3] = [s[1].stop for s in slices]
    rows[:, 4] = [s[0].stop for s in slices]
    rows[:, 5] = med
    return rows


def box_rows_to_objects(*, rows: np.ndarray, width: int, height: int) -> list[ObjectBox]:
    """Typed boxes from stored rows; areas are rescaled to an 84x84 image."""
    scale = (84.0 * 84.0) / float(width * height)
    out = []
    for inst, x1, y1, x2, y2, dist in rows:
        area = max(0.0, x2 - x1) * max(0.0, y2 - y1) * scale
        out.append(ObjectBox(int(inst), (int(x1), int(y1), int(x2), int(y2)), float(area), float(dist)))
    return out


def visited_mask(*, rows: np.ndarray, width: int, height: int) -> np.ndarray:
    """(B,) bool: which box rows satisfy the AVD rule (vectorised twin of ObjectBox.visited)."""
    if rows.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    scale = (84.0 * 84.0) / float(width * height)
    area = np.clip(rows[:, 3] - rows[:, 1], 0, None) * np.clip(rows[:, 4] - rows[:, 2], 0, None) * scale
    return (area > MIN_BOX_AREA_PX_84) & (rows[:, 5] < MAX_OBJECT_DISTANCE_M)
