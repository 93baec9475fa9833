"""The data of a procedural house: rooms, walls, placed objects, and the grids they live on.

Shared by the generator (:mod:`procedural`, :mod:`furnishing`), the PyBullet builder, the
navigability raster and the exporter, so none of them depends on how a house is grown.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from backends.pybullet.furniture import Part

UNIT = 0.1  # layout grid (m)
RASTER = 0.05  # furniture placement raster (m)
WALL_T = 0.1  # wall thickness (m)
LINTEL_Z = 2.05


@dataclass(frozen=True)
class Room:
    """A room: the layout-grid rectangles it is made of (metres, x0 y0 x1 y1) and its type."""

    index: int
    rects: tuple[tuple[float, float, float, float], ...]
    kind: str
    floor_texture: tuple[str, int]

    @property
    def area(self) -> float:
        return float(sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in self.rects))


@dataclass(frozen=True)
class PlacedObject:
    """A furniture object in world coordinates: instance id (>= 1), category and parts."""

    instance_id: int
    category: str
    parts: tuple[Part, ...]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        c = np.array([p.center for p in self.parts])
        h = np.array([p.half for p in self.parts])
        return (c - h).min(axis=0), (c + h).max(axis=0)


@dataclass
class HouseLayout:
    """Everything needed to build (and rasterise) a house. World frame: floor at z = 0."""

    rooms: list[Room]
    room_map: np.ndarray  # (rows, cols) int room index on the UNIT grid, -1 outside
    walls: list[Part]  # wall pieces and lintels (boxes)
    objects: list[PlacedObject]
    ceiling_height: float
    wall_texture: tuple[str, int]
    doors: list[tuple[float, float, float, float]] = field(default_factory=list)  # x0 y0 x1 y1 gaps

    @property
    def extent(self) -> tuple[float, float]:
        rows, cols = self.room_map.shape
        return cols * UNIT, rows * UNIT

    @property
    def floor_area(self) -> float:
        return float((self.room_map >= 0).sum()) * UNIT * UNIT
