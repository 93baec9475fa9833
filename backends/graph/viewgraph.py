"""The viewpoint graph the graph backend moves on: nodes on the floor, K views per node, edges.

An AVD-style scene is a set of *nodes* (positions on the floor, about 0.3 m apart), each holding
``K`` views (12 for the avd-like profile: a 30 deg turn moves to the next view), and undirected
*edges* between nodes the agent can hop between in a straight line. Views of a node are ordered
counter-clockwise: view ``k + 1`` is what TURN_LEFT from view ``k`` shows.

Forward rule (the one documented in the final report and in ``forward_table``): from view
``(n, k)`` with heading ``h`` the agent hops to the neighbour ``m`` of ``n`` whose bearing from
``n`` is closest to ``h``; the hop is *refused* (the agent stays, collided bit set) when that
bearing differs from ``h`` by more than ``cone_deg`` (default 30 deg, paper Section 2.1) or when ``n``
has no neighbour at all. Edges only exist for straight moves that do not collide (built scenes
check the segment on the NavGrid; AVD scenes use the dataset's recorded translate links), so "the
straight move collides" is the same as "there is no edge". On arrival the agent takes the view of
``m`` whose heading is closest to ``h``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from core.errors import SceneLoadError
from core.types import Pose


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Wrap radians to (-pi, pi]."""
    return np.arctan2(np.sin(angle), np.cos(angle))


@dataclass(frozen=True, eq=False)
class ViewGraph:
    """Nodes (positions), per-node view headings and undirected edges of one scene.

    ``positions`` (N, 2) float metres; ``view_headings`` (N, K) radians, view ``k + 1`` being a
    CCW turn from view ``k``; ``edges`` (E, 2) int node index pairs with ``i < j``.
    """

    positions: np.ndarray
    view_headings: np.ndarray
    edges: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        pos = np.asarray(self.positions, dtype=np.float64)
        heads = np.asarray(self.view_headings, dtype=np.float64)
        edges = np.asarray(self.edges, dtype=np.int64).reshape(-1, 2)
        if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] == 0:
            raise SceneLoadError(f"viewpoint graph: positions must be (N, 2) with N > 0, got {pos.shape}")
        if heads.ndim != 2 or heads.shape[0] != pos.shape[0] or heads.shape[1] < 1:
            raise SceneLoadError(
                f"viewpoint graph: view_headings must be (N, K) with N = {pos.shape[0]}, got {heads.shape}"
            )
        if not (np.isfinite(pos).all() and np.isfinite(heads).all()):
            raise SceneLoadError("viewpoint graph: positions and headings must be finite")
        if edges.size and (edges.min() < 0 or edges.max() >= pos.shape[0] or (edges[:, 0] == edges[:, 1]).any()):
            raise SceneLoadError(
                f"viewpoint graph: edges must join two different nodes in [0, {pos.shape[0]}), got bad pairs"
            )
        if edges.size:  # canonical form: i < j, no duplicates
            edges = np.unique(np.sort(edges, axis=1), axis=0)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "view_headings", wrap_angle(heads))
        object.__setattr__(self, "edges", edges)

    # ------------------------------------------------------------------ shape

    @property
    def num_nodes(self) -> int:
        return int(self.positions.shape[0])

    @property
    def num_headings(self) -> int:
        return int(self.view_headings.shape[1])

    @property
    def num_views(self) -> int:
        return self.num_nodes * self.num_headings

    def view_index(self, node: int, heading: int) -> int:
        """Flat index of view ``(node, heading)`` in the cache's view arrays."""
        return int(node) * self.num_headings + int(heading)

    def view_pose(self, node: int, heading: int) -> Pose:
        x, y = self.positions[node]
        return Pose(x=float(x), y=float(y), heading=float(self.view_headings[node, heading]))

    # ------------------------------------------------------------------ topology

    def _directed(self) -> tuple[np.ndarray, np.ndarray]:
        if self.edges.size == 0:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty
        return (
            np.concatenate([self.edges[:, 0], self.edges[:, 1]]),
            np.concatenate([self.edges[:, 1], self.edges[:, 0]]),
        )

    def neighbours(self, node: int) -> np.ndarray:
        src, dst = self._directed()
        return np.sort(dst[src == node])

    def components(self) -> tuple[int, np.ndarray]:
        """(number of connected components, component label per node)."""
        n = self.num_nodes
        src, dst = self._directed()
        adj = coo_matrix((np.ones(src.shape[0]), (src, dst)), shape=(n, n))
        count, labels = connected_components(adj, directed=False)
        return int(count), labels

    def largest_component(self) -> tuple[ViewGraph, np.ndarray]:
        """The subgraph of the largest connected component and the kept old node indices.

        Ties are broken by the lowest node index so the choice is deterministic.
        """
        count, labels = self.components()
        if count == 1:
            return self, np.arange(self.num_nodes)
        sizes = np.bincount(labels)
        keep_label = int(np.argmax(sizes))  # argmax returns the first maximum: deterministic
        kept = np.flatnonzero(labels == keep_label)
        remap = np.full(self.num_nodes, -1, dtype=np.int64)
        remap[kept] = np.arange(kept.size)
        edges = remap[self.edges] if self.edges.size else self.edges
        edges = edges[(edges >= 0).all(axis=1)] if edges.size else edges
        return ViewGraph(self.positions[kept], self.view_headings[kept], edges), kept

    # ------------------------------------------------------------------ motion

    def forward_table(self, *, cone_deg: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
        """``(next_node, next_heading)``, both (N, K) int64; ``next_node == -1`` where refused.

        See the module docstring for the rule. Vectorised over directed edges per heading.
        """
        key = ("forward", float(cone_deg))
        if key in self._cache:
            return self._cache[key]
        n, k_count = self.num_nodes, self.num_headings
        next_node = np.full((n, k_count), -1, dtype=np.int64)
        next_heading = np.full((n, k_count), -1, dtype=np.int64)
        src, dst = self._directed()
        if src.size:
            d = self.positions[dst] - self.positions[src]
            bearing = np.arctan2(d[:, 1], d[:, 0])
            cone = math.radians(cone_deg) + 1e-9
            for k in range(k_count):
                diff = np.abs(wrap_angle(bearing - self.view_headings[src, k]))
                # Best-aligned neighbour per source node: sort by (node, misalignment), take firsts.
                order = np.lexsort((dst, diff, src))
                first = order[np.unique(src[order], return_index=True)[1]]
                ok = first[diff[first] <= cone]
                next_node[src[ok], k] = dst[ok]
                arrive = np.abs(wrap_angle(self.view_headings[dst[ok]] - self.view_headings[src[ok], k][:, None]))
                next_heading[src[ok], k] = np.argmin(arrive, axis=1)
        self._cache[key] = (next_node, next_heading)
        return next_node, next_heading

    def turn_table(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) heading indices, (K,) each: CCW and CW neighbours of every view."""
        k = np.arange(self.num_headings)
        return (k + 1) % self.num_headings, (k - 1) % self.num_headings

    def nearest_view(self, *, x: float, y: float, heading: float) -> tuple[int, int]:
        """The view closest to a pose: nearest node (Euclidean), then nearest heading there."""
        d2 = np.sum((self.positions - np.array([x, y])) ** 2, axis=1)
        node = int(np.argmin(d2))
        k = int(np.argmin(np.abs(wrap_angle(self.view_headings[node] - heading))))
        return node, k

    def turn_step_sign(self) -> float:
        """Median signed heading change from view k to k+1 (positive when views are CCW-ordered)."""
        step = wrap_angle(np.roll(self.view_headings, -1, axis=1) - self.view_headings)
        return float(np.median(step))


def regular_headings(*, num_nodes: int, num_headings: int) -> np.ndarray:
    """(N, K) headings k * 2 pi / K, used by built scenes (exact turn steps)."""
    base = np.arange(num_headings) * (2.0 * math.pi / num_headings)
    return np.broadcast_to(wrap_angle(base), (num_nodes, num_headings)).copy()
