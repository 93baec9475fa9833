"""Ground-truth navigability: a top-down traversable grid with geodesic distances.

Backends build a :class:`NavGrid` from their scene; oracles and metrics query it. Geodesics use
scikit-image's ``MCP_Geometric`` (a maintained fast-marching-style minimum-cost-path solver on an
8-connected grid) rather than a hand-written Dijkstra.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from skimage.graph import MCP_Geometric

_UNREACHABLE = np.inf


@dataclass(frozen=True, eq=False)
class NavGrid:
    """``traversable[row, col]`` is True where the agent's centre may stand.

    Row index grows with ``y`` and column index with ``x``: cell ``(r, c)`` covers
    ``x in [origin_x + c*s, origin_x + (c+1)*s)`` and likewise for ``y``.
    """

    traversable: np.ndarray  # (H, W) bool
    origin: tuple[float, float]  # world (x, y) of the corner of cell (0, 0)
    cell_size: float
    floor_z: float = 0.0
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.traversable.shape

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        return (
            int(math.floor((y - self.origin[1]) / self.cell_size)),
            int(math.floor((x - self.origin[0]) / self.cell_size)),
        )

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        return (
            self.origin[0] + (col + 0.5) * self.cell_size,
            self.origin[1] + (row + 0.5) * self.cell_size,
        )

    def in_bounds(self, row: int, col: int) -> bool:
        h, w = self.traversable.shape
        return 0 <= row < h and 0 <= col < w

    def is_traversable(self, x: float, y: float) -> bool:
        r, c = self.world_to_cell(x, y)
        return self.in_bounds(r, c) and bool(self.traversable[r, c])

    def _costs(self) -> np.ndarray:
        if "costs" not in self._cache:
            self._cache["costs"] = np.where(self.traversable, 1.0, _UNREACHABLE)
        return self._cache["costs"]

    def geodesic_from(self, x: float, y: float) -> np.ndarray:
        """Geodesic distance in metres from world point (x, y) to every cell (inf if unreachable)."""
        key = ("geo",) + self.world_to_cell(x, y)
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        r, c = key[1], key[2]
        if not (self.in_bounds(r, c) and self.traversable[r, c]):
            dist = np.full(self.traversable.shape, _UNREACHABLE)
        else:
            mcp = MCP_Geometric(self._costs(), fully_connected=True)
            cum, _ = mcp.find_costs([(r, c)])
            dist = np.where(np.isfinite(cum), cum * self.cell_size, _UNREACHABLE)
        geo_keys = [k for k in self._cache if isinstance(k, tuple)]
        if len(geo_keys) > 64:  # bound memory: drop the oldest geodesic fields
            for k in geo_keys[:32]:
                del self._cache[k]
        self._cache[key] = dist
        return dist

    def geodesic_distance(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        """Geodesic distance in metres between two world points (inf if unreachable)."""
        r, c = self.world_to_cell(*b)
        if not self.in_bounds(r, c):
            return _UNREACHABLE
        return float(self.geodesic_from(*a)[r, c])

    def shortest_path(self, a: tuple[float, float], b: tuple[float, float]) -> list[tuple[float, float]]:
        """World-coordinate waypoints (cell centres) of a shortest path, [] if unreachable."""
        ra, ca = self.world_to_cell(*a)
        rb, cb = self.world_to_cell(*b)
        if not (self.in_bounds(ra, ca) and self.in_bounds(rb, cb)):
            return []
        if not (self.traversable[ra, ca] and self.traversable[rb, cb]):
            return []
        mcp = MCP_Geometric(self._costs(), fully_connected=True)
        cum, _ = mcp.find_costs([(ra, ca)], [(rb, cb)])
        if not np.isfinite(cum[rb, cb]):
            return []
        return [self.cell_to_world(r, c) for r, c in mcp.traceback((rb, cb))]

    def reachable_from(self, x: float, y: float) -> np.ndarray:
        """Boolean mask of cells reachable from (x, y)."""
        return np.isfinite(self.geodesic_from(x, y))

    def reachable_area(self, x: float, y: float) -> float:
        return float(self.reachable_from(x, y).sum()) * self.cell_size**2
