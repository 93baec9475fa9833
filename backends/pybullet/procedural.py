"""Seeded generator of procedural indoor houses (the layout only; ``builder`` turns it into bodies).

A house is grown in three steps, all on a 0.1 m layout grid so walls line up exactly:

1. *Partition*: the footprint (20-60 m^2 flats for ``small``, 100-300 m^2 houses for ``large``)
   is split by recursive binary partition into leaf rectangles; large houses first split off a
   corridor strip along their long axis. One corner leaf may be cut away (an L-shaped outline) and
   neighbouring leaves may merge into one room (L-shaped and open-plan rooms).
2. *Walls and doors*: walls run wherever two cells of the grid belong to different rooms (or to a
   room and the outside); a random spanning tree of the room adjacency graph, plus a few extra
   edges, gets doors, so every room is reachable. Doors keep a lintel above 2.05 m.
3. *Furniture*: each room gets a type from its size (bathroom, kitchen, living room, bedroom,
   office, corridor) and a seeded set of objects from :mod:`furniture`, placed against walls or
   free-standing by rejection sampling on a 0.05 m occupancy raster that keeps door zones free;
   small objects (books, vases, laptops) stand on tables, desks and shelves.

Everything is drawn from one ``numpy.random.Generator``, so a seed fixes the house.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from backends.pybullet.furniture import CATALOGUE, SMALL_ITEMS, Part, footprint, place_parts, sample_size

UNIT = 0.1  # layout grid (m)
RASTER = 0.05  # furniture placement raster (m)
WALL_T = 0.1  # wall thickness (m)
LINTEL_Z = 2.05
_CLEARANCE = 0.25  # agent radius (m) the furniture placement keeps every room reachable for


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


# --------------------------------------------------------------------------- partition


def _split(rect, rng, target, min_side, out):
    x0, y0, x1, y1 = rect
    w, h = x1 - x0, y1 - y0
    area = w * h * UNIT * UNIT
    can_x, can_y = w >= 2 * min_side, h >= 2 * min_side
    if area <= target * rng.uniform(0.8, 1.5) or not (can_x or can_y):
        out.append(rect)
        return
    along_x = can_x and (w >= h or not can_y)
    lo, hi = (x0, x1) if along_x else (y0, y1)
    cut = int(round(lo + (hi - lo) * rng.uniform(0.35, 0.65)))
    cut = min(max(cut, lo + min_side), hi - min_side)
    if along_x:
        _split((x0, y0, cut, y1), rng, target, min_side, out)
        _split((cut, y0, x1, y1), rng, target, min_side, out)
    else:
        _split((x0, y0, x1, cut), rng, target, min_side, out)
        _split((x0, cut, x1, y1), rng, target, min_side, out)


def _label_map(rects, shape):
    lab = np.full(shape, -1, np.int32)
    for i, (x0, y0, x1, y1) in enumerate(rects):
        lab[y0:y1, x0:x1] = i
    return lab


def _adjacent_pairs(lab: np.ndarray) -> dict[tuple[int, int], int]:
    """Unordered pairs of labels (>= 0) touching across a grid edge, with the shared length in cells."""
    pairs: dict[tuple[int, int], int] = {}
    for a, b in ((lab[:, :-1], lab[:, 1:]), (lab[:-1, :], lab[1:, :])):
        m = (a != b) & (a >= 0) & (b >= 0)
        lo, hi = np.minimum(a[m], b[m]), np.maximum(a[m], b[m])
        keys, counts = np.unique(lo.astype(np.int64) * 100000 + hi, return_counts=True)
        for k, n in zip(keys.tolist(), counts.tolist()):
            pairs[(k // 100000, k % 100000)] = pairs.get((k // 100000, k % 100000), 0) + n
    return pairs


def _connected(labels: set[int], pairs) -> bool:
    if not labels:
        return False
    seen, todo = set(), [next(iter(labels))]
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        seen.add(n)
        todo += [b if a == n else a for a, b in pairs if n in (a, b) and a in labels and b in labels]
    return seen == labels


def _partition(rng: np.random.Generator, size: str):
    if size == "small":
        area, target, min_side = rng.uniform(24, 58), rng.uniform(7, 14), 20
    else:
        area, target, min_side = rng.uniform(115, 295), rng.uniform(14, 28), 24
    aspect = rng.uniform(1.0, 1.8)
    w = int(round(np.sqrt(area * aspect) / UNIT))
    h = int(round(area / (w * UNIT) / UNIT))
    leaves: list[tuple[int, int, int, int]] = []
    corridor = None
    if size == "large" and rng.random() < 0.7:
        cw = int(round(rng.uniform(1.2, 1.6) / UNIT))
        if w >= h:
            c0 = int(round(h / 2 + rng.uniform(-0.15, 0.15) * h - cw / 2))
            corridor = (0, c0, w, c0 + cw)
            halves = [(0, 0, w, c0), (0, c0 + cw, w, h)]
        else:
            c0 = int(round(w / 2 + rng.uniform(-0.15, 0.15) * w - cw / 2))
            corridor = (c0, 0, c0 + cw, h)
            halves = [(0, 0, c0, h), (c0 + cw, 0, w, h)]
        for half in halves:
            _split(half, rng, target, min_side, leaves)
        leaves.append(corridor)
    else:
        _split((0, 0, w, h), rng, target, min_side, leaves)
    lab = _label_map(leaves, (h, w))
    # cut one corner leaf away for an L-shaped outline, if the rest stays connected and big enough
    if len(leaves) >= 4 and rng.random() < 0.5:
        min_area = 20.0 if size == "small" else 100.0
        corners = [i for i, (x0, y0, x1, y1) in enumerate(leaves) if (x0 == 0 or x1 == w) and (y0 == 0 or y1 == h) and leaves[i] != corridor]
        i = int(rng.choice(corners)) if corners else -1
        if i >= 0:
            x0, y0, x1, y1 = leaves[i]
            rest = set(range(len(leaves))) - {i}
            left = (lab >= 0).sum() - (x1 - x0) * (y1 - y0)
            if left * UNIT * UNIT >= min_area and _connected(rest, _adjacent_pairs(lab)):
                lab[lab == i] = -1
    return leaves, lab, corridor


# --------------------------------------------------------------------------- rooms, walls, doors


def _boundary_runs(rmap: np.ndarray):
    """Wall runs between different rooms: (orientation, line, start, end, room_a, room_b) in cells.

    ``v`` runs lie on x = line between columns line-1 (room_a) and line (room_b); ``h`` runs on
    y = line between rows line-1 (room_a) and line (room_b).
    """
    pad = np.pad(rmap, 1, constant_values=-1)
    runs = []
    for orient, a_all, b_all in (("v", pad[1:-1, :-1], pad[1:-1, 1:]), ("h", pad[:-1, 1:-1].T, pad[1:, 1:-1].T)):
        # a_all[r, c] / b_all[r, c]: cells on both sides of boundary line c ("v") at row r
        for line in range(a_all.shape[1]):
            a, b = a_all[:, line], b_all[:, line]
            diff = (a != b) & ((a >= 0) | (b >= 0))
            if not diff.any():
                continue
            key = np.where(diff, a.astype(np.int64) * 100000 + b, -(10**12))
            change = np.flatnonzero(np.diff(key) != 0) + 1
            starts = np.concatenate([[0], change])
            ends = np.concatenate([change, [len(key)]])
            for s, e in zip(starts.tolist(), ends.tolist()):
                if diff[s]:
                    runs.append((orient, line, s, e, int(a[s]), int(b[s])))
    return runs


def _rooms_and_doors(rng, leaves, lab, corridor, size):
    n = len(leaves)
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    pairs = _adjacent_pairs(lab)
    merge_p = 0.15 if size == "small" else 0.3
    corridor_i = leaves.index(corridor) if corridor is not None else -1
    for (a, b), shared in pairs.items():
        if corridor_i in (a, b) or shared < 10 or rng.random() >= merge_p:
            continue
        ra, rb = find(a), find(b)
        if ra != rb and sum(find(i) in (ra, rb) for i in range(n)) <= 3:
            parent[rb] = ra
    door_w_lo, door_w_hi = (0.85, 1.0) if size == "small" else (0.9, 1.2)
    while True:
        roots = sorted({find(i) for i in range(n) if (lab == i).any()})
        index = {r: k for k, r in enumerate(roots)}
        lut = np.array([index.get(find(i), -1) for i in range(n)] + [-1], np.int32)
        rmap = lut[lab]  # lab == -1 picks the trailing -1
        runs = [r for r in _boundary_runs(rmap) if r[4] >= 0 and r[5] >= 0]
        min_len = int(np.ceil((door_w_hi + 0.4) / UNIT))
        eligible: dict[tuple[int, int], list] = {}
        for run in runs:
            if run[3] - run[2] >= min_len:
                eligible.setdefault(tuple(sorted((run[4], run[5]))), []).append(run)
        # spanning tree (Kruskal on random weights; corridor edges first so rooms open onto it)
        corr_room = index.get(find(corridor_i), -2) if corridor_i >= 0 else -2
        edges = sorted(eligible, key=lambda e: rng.random() - (1.0 if corr_room in e else 0.0))
        comp = list(range(len(roots)))

        def cfind(i):
            while comp[i] != i:
                i = comp[i]
            return i

        chosen = []
        for e in edges:
            ca, cb = cfind(e[0]), cfind(e[1])
            if ca != cb:
                comp[cb] = ca
                chosen.append(e)
            elif rng.random() < 0.25:
                chosen.append(e)
        if len({cfind(i) for i in range(len(roots))}) == 1:
            break
        # a room without a wall long enough for a door: merge it with its longest neighbour
        lonely = next(i for i in range(len(roots)) if cfind(i) != cfind(0))
        best = max(
            ((r[3] - r[2], r) for r in runs if lonely in (r[4], r[5])), key=lambda t: t[0], default=None
        )
        if best is None:
            raise RuntimeError("procedural house generator produced an unreachable room")
        run = best[1]
        other = run[5] if run[4] == lonely else run[4]
        leaf_a = next(i for i in range(n) if (lab == i).any() and index[find(i)] == lonely)
        leaf_b = next(i for i in range(n) if (lab == i).any() and index[find(i)] == other)
        parent[find(leaf_a)] = find(leaf_b)
    doors = {}
    for e in chosen:
        orient, line, s, t, a, b = eligible[e][int(rng.integers(len(eligible[e])))]
        width = rng.uniform(door_w_lo, door_w_hi)
        lo, hi = s * UNIT + 0.2 + width / 2, t * UNIT - 0.2 - width / 2
        c = rng.uniform(lo, hi)
        doors.setdefault((orient, line, s), []).append((c - width / 2, c + width / 2))
    members = {k: tuple(leaves[i] for i in range(n) if (lab == i).any() and index[find(i)] == k) for k in range(len(roots))}
    return rmap, runs, doors, members, (index.get(find(corridor_i)) if corridor_i >= 0 else None)


def _walls(rmap, doors, height, texture):
    """Wall boxes (with door gaps and lintels) along every run between different rooms / outside."""
    pieces: list[Part] = []
    gaps_out = []
    rgba = (1.0, 1.0, 1.0, 1.0)
    for orient, line, s, t, a, b in _boundary_runs(rmap):
        pos = line * UNIT
        start, end = s * UNIT, t * UNIT
        gaps = sorted(doors.get((orient, line, s), []))
        cuts = [start - WALL_T / 2] + [g for gap in gaps for g in gap] + [end + WALL_T / 2]
        for lo, hi in zip(cuts[0::2], cuts[1::2]):
            if hi - lo > 1e-6:
                pieces.append(_wall_box(orient, pos, lo, hi, 0.0, height, rgba, texture))
        for lo, hi in gaps:
            pieces.append(_wall_box(orient, pos, lo, hi, LINTEL_Z, height, rgba, texture))
            gaps_out.append((pos - WALL_T / 2, lo, pos + WALL_T / 2, hi) if orient == "v" else (lo, pos - WALL_T / 2, hi, pos + WALL_T / 2))
    return pieces, gaps_out


def _wall_box(orient, pos, lo, hi, z0, z1, rgba, texture) -> Part:
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    zc, hz = (z0 + z1) / 2, (z1 - z0) / 2
    if orient == "v":
        return Part("box", (pos, mid, zc), (WALL_T / 2, half, hz), rgba, texture)
    return Part("box", (mid, pos, zc), (half, WALL_T / 2, hz), rgba, texture)


# --------------------------------------------------------------------------- furniture

_ROOM_CONTENTS: dict[str, list[tuple[str, float, int]]] = {
    # (category, probability of each try, tries)
    "bathroom": [("toilet", 1.0, 1), ("sink", 1.0, 1), ("bathtub", 0.7, 1), ("washing_machine", 0.3, 1), ("box", 0.4, 1), ("plant", 0.2, 1)],
    "kitchen": [("fridge", 1.0, 1), ("counter", 1.0, 2), ("stove", 0.9, 1), ("sink", 0.6, 1), ("table", 0.8, 1), ("plant", 0.4, 1), ("box", 0.4, 2)],
    "living": [("sofa", 1.0, 1), ("tv_stand", 0.9, 1), ("coffee_table", 0.8, 1), ("armchair", 0.7, 2), ("shelf", 0.8, 2), ("plant", 0.7, 2), ("lamp", 0.7, 1), ("table", 0.4, 1), ("box", 0.4, 2)],
    "bedroom": [("bed", 1.0, 1), ("nightstand", 0.8, 2), ("wardrobe", 0.9, 1), ("dresser", 0.4, 1), ("desk", 0.4, 1), ("lamp", 0.5, 1), ("plant", 0.4, 1), ("box", 0.5, 2)],
    "office": [("desk", 1.0, 2), ("shelf", 0.9, 2), ("plant", 0.6, 1), ("lamp", 0.6, 1), ("box", 0.7, 2), ("armchair", 0.3, 1)],
    "corridor": [("plant", 0.6, 2), ("shelf", 0.3, 1), ("box", 0.4, 1), ("lamp", 0.3, 1)],
}
_FLOORS = {"bathroom": "tile", "kitchen": "tile", "living": "wood", "bedroom": "carpet", "office": "wood", "corridor": "wood"}


def _room_kinds(rng, areas: list[float], corridor: int | None, size: str) -> list[str]:
    order = sorted(range(len(areas)), key=lambda i: areas[i])
    kinds = ["bedroom"] * len(areas)
    if corridor is not None:
        kinds[corridor] = "corridor"
    rest = [i for i in order if i != corridor]
    if not rest:
        return kinds
    kinds[rest[-1]] = "living"
    if len(rest) >= 2:
        kinds[rest[0]] = "bathroom" if areas[rest[0]] < 12 else "kitchen"
    if len(rest) >= 3:
        kinds[rest[1]] = "kitchen" if kinds[rest[0]] == "bathroom" else "office"
    if size == "large":
        for i in rest[2:-1]:
            if rng.random() < 0.2:
                kinds[i] = "office"
            elif areas[i] < 8 and rng.random() < 0.5:
                kinds[i] = "bathroom"
    return kinds


class _Placer:
    """Rejection sampling of object footprints on a boolean raster of free floor."""

    def __init__(self, rmap: np.ndarray, walls: list[Part], door_gaps, rng):
        self.rng = rng
        k = int(round(UNIT / RASTER))
        self.rooms = np.kron(rmap, np.ones((k, k), np.int32))
        self.blocked = self.rooms < 0  # walls, objects and door zones: where nothing may be put
        for w in walls:
            if w.zmin() < LINTEL_Z - 1e-6:  # lintels span door gaps overhead: not in the way
                self._mark(w.center[0], w.center[1], w.half[0], w.half[1], 0.0)
        self.solid = self.blocked.copy()  # walls and objects only: what the agent cannot cross
        self.door_cells = []
        for x0, y0, x1, y1 in door_gaps:
            self.door_cells.append((int((y0 + y1) / 2 / RASTER), int((x0 + x1) / 2 / RASTER)))
            # keep 0.9 m in front of and behind each door free, across its full width
            if x1 - x0 < y1 - y0:
                self._mark((x0 + x1) / 2, (y0 + y1) / 2, 0.95, (y1 - y0) / 2 + 0.05, 0.0)
            else:
                self._mark((x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2 + 0.05, 0.95, 0.0)
        self._windows: dict[int, tuple[int, int, int, int]] = {}
        self._baseline: dict[int, tuple[int, int]] = {}

    def _window(self, room: int) -> tuple[int, int, int, int]:
        """Raster window of a room plus 1 m around it (its doors' zones on both sides): walls
        separate rooms, so a placement can only change connectivity inside this window."""
        if room not in self._windows:
            rows, cols = np.nonzero(self.rooms == room)
            m = int(round(1.0 / RASTER))
            h, w = self.rooms.shape
            self._windows[room] = (max(rows.min() - m, 0), min(rows.max() + m + 1, h), max(cols.min() - m, 0), min(cols.max() + m + 1, w))
        return self._windows[room]

    def _connectivity(self, solid: np.ndarray, room: int) -> tuple[int, int]:
        """(number of distinct regions this room's doors fall in, cells of the largest region) in
        the room's window, for an agent of radius _CLEARANCE: placements must not cut a door off
        or wall in free space."""
        r0, r1, c0, c1 = self._window(room)
        free = ~solid[r0:r1, c0:c1]
        clear = ndimage.distance_transform_edt(free) * RASTER - RASTER / 2 >= _CLEARANCE
        labels, n = ndimage.label(clear, structure=np.ones((3, 3), bool))
        if n == 0:
            return 0, 0
        at_doors = {int(labels[r - r0, c - c0]) for r, c in self.door_cells if r0 <= r < r1 and c0 <= c < c1}
        largest = int(np.bincount(labels.ravel())[1:].max())
        return len(at_doors), largest

    def keeps_connected(self, room: int, cx, cy, hx, hy) -> bool:
        rs, cs, _ = self._slices(cx, cy, hx, hy, 0.0)
        if room not in self._baseline:
            self._baseline[room] = self._connectivity(self.solid, room)
        split0, largest0 = self._baseline[room]
        trial = self.solid.copy()
        trial[rs, cs] = True
        split, largest = self._connectivity(trial, room)
        lost = trial[rs, cs].size + int(1.0 / RASTER**2)  # the footprint itself, plus 1 m^2 of slack
        return split <= split0 and largest >= largest0 - lost

    def _slices(self, cx, cy, hx, hy, margin):
        r0 = int(np.floor((cy - hy - margin) / RASTER + 1e-6))
        r1 = int(np.ceil((cy + hy + margin) / RASTER - 1e-6))
        c0 = int(np.floor((cx - hx - margin) / RASTER + 1e-6))
        c1 = int(np.ceil((cx + hx + margin) / RASTER - 1e-6))
        return slice(max(r0, 0), max(r1, 0)), slice(max(c0, 0), max(c1, 0)), (r0, r1, c0, c1)

    def _mark(self, cx, cy, hx, hy, margin):
        rs, cs, _ = self._slices(cx, cy, hx, hy, margin)
        self.blocked[rs, cs] = True

    def fits(self, room, cx, cy, hx, hy) -> bool:
        rs, cs, (r0, r1, c0, c1) = self._slices(cx, cy, hx, hy, 0.0)
        rows, cols = self.rooms.shape
        if r0 < 0 or c0 < 0 or r1 > rows or c1 > cols:
            return False
        return bool((self.rooms[rs, cs] == room).all() and not self.blocked[rs, cs].any())

    def take(self, cx, cy, hx, hy):
        self._mark(cx, cy, hx, hy, 0.05)
        rs, cs, _ = self._slices(cx, cy, hx, hy, 0.0)
        self.solid[rs, cs] = True
        self._baseline.clear()  # neighbouring windows overlap this footprint: recompute lazily

    def random_cell(self, room) -> tuple[float, float] | None:
        free = np.flatnonzero((self.rooms == room) & ~self.blocked)
        if free.size == 0:
            return None
        r, c = np.unravel_index(int(free[int(self.rng.integers(free.size))]), self.rooms.shape)
        return (c + 0.5) * RASTER, (r + 0.5) * RASTER


def _furnish(rng, rooms: list[Room], runs, placer: _Placer, size: str) -> list[PlacedObject]:
    objects: list[PlacedObject] = []
    clutter = 1.4 if size == "small" else 1.0

    def add(category, parts):
        objects.append(PlacedObject(instance_id=len(objects) + 1, category=category, parts=tuple(parts)))

    def put_on_top(obj_parts, count):
        top = max(obj_parts, key=lambda p: p.zmax())
        for _ in range(count):
            cat = SMALL_ITEMS[int(rng.integers(len(SMALL_ITEMS) - 1))]  # not boxes on top
            spec = CATALOGUE[cat]
            s = sample_size(spec, rng)
            k = int(rng.integers(4))
            hx, hy = footprint(s, k)
            if hx * 2 > top.half[0] * 2 - 0.04 or hy * 2 > top.half[1] * 2 - 0.04:
                continue
            x = top.center[0] + rng.uniform(-1, 1) * (top.half[0] - hx - 0.02)
            y = top.center[1] + rng.uniform(-1, 1) * (top.half[1] - hy - 0.02)
            add(cat, place_parts(spec.build(s, rng), x=x, y=y, z=top.zmax(), quarter_turns=k))

    for room in rooms:
        walls_of_room = [r for r in runs if room.index in (r[4], r[5]) and r[4] != r[5]]
        for cat, prob, tries in _ROOM_CONTENTS[room.kind]:
            for _ in range(tries):
                if rng.random() >= min(1.0, prob * clutter):
                    continue
                spec = CATALOGUE[cat]
                s = sample_size(spec, rng)
                for _attempt in range(12):
                    if spec.against_wall and walls_of_room:
                        orient, line, st, en, a, b = walls_of_room[int(rng.integers(len(walls_of_room)))]
                        inward = 1.0 if b == room.index else -1.0  # room on the +x/+y side of the line
                        # back (+y local) points outwards: quarter turns for outward -x, +x, -y, +y
                        k = {("v", 1.0): 1, ("v", -1.0): 3, ("h", 1.0): 2, ("h", -1.0): 0}[(orient, inward)]
                        hx, hy = footprint(s, k)
                        along_half = hy if orient == "v" else hx
                        lo, hi = st * UNIT + along_half + 0.06, en * UNIT - along_half - 0.06
                        if hi <= lo:
                            continue
                        t = rng.uniform(lo, hi)
                        off = line * UNIT + inward * (WALL_T / 2 + 0.03 + (hx if orient == "v" else hy))
                        x, y = (off, t) if orient == "v" else (t, off)
                    else:
                        cell = placer.random_cell(room.index)
                        if cell is None:
                            break
                        x, y = cell
                        k = int(rng.integers(4))
                        hx, hy = footprint(s, k)
                    if not placer.fits(room.index, x, y, hx, hy) or not placer.keeps_connected(room.index, x, y, hx, hy):
                        continue
                    placer.take(x, y, hx, hy)
                    parts = place_parts(spec.build(s, rng), x=x, y=y, z=0.0, quarter_turns=k)
                    add(cat, parts)
                    if cat == "tv_stand":
                        tv = CATALOGUE["tv"]
                        ts = sample_size(tv, rng)
                        ts = (min(ts[0], s[0] - 0.1), ts[1], ts[2])
                        add("tv", place_parts(tv.build(ts, rng), x=x, y=y, z=s[2], quarter_turns=k))
                    elif spec.surface and rng.random() < 0.7:
                        put_on_top(parts, int(rng.integers(1, 3)))
                    if cat in ("table", "desk"):
                        _chairs_around(rng, placer, room.index, x, y, hx, hy, cat, add)
                    break
    return objects


def _chairs_around(rng, placer, room, x, y, hx, hy, cat, add):
    spec = CATALOGUE["chair"]
    sides = [(0.0, -1.0), (0.0, 1.0), (-1.0, 0.0), (1.0, 0.0)]
    n = 1 if cat == "desk" else int(rng.integers(2, 5))
    for dx, dy in sides[: max(n, 1)] if cat != "desk" else [sides[int(rng.integers(4))]]:
        s = sample_size(spec, rng)
        k = {(0.0, -1.0): 2, (0.0, 1.0): 0, (-1.0, 0.0): 1, (1.0, 0.0): 3}[(dx, dy)]
        chx, chy = footprint(s, k)
        cx = x + dx * (hx + chx - 0.1)
        cy = y + dy * (hy + chy - 0.1)
        if placer.fits(room, cx, cy, chx, chy) and placer.keeps_connected(room, cx, cy, chx, chy):
            placer.take(cx, cy, chx, chy)
            add("chair", place_parts(spec.build(s, rng), x=cx, y=cy, z=0.0, quarter_turns=k))


# --------------------------------------------------------------------------- entry points


def generate_house(*, seed: int, size: str) -> HouseLayout:
    """A seeded house of ``size`` ``small`` (AVD-like, 20-60 m^2, cluttered) or ``large``
    (MP3D-like, 100-300 m^2, open)."""
    if size not in ("small", "large"):
        raise ValueError(f"house size must be 'small' or 'large', got {size!r}")
    rng = np.random.default_rng(seed)
    leaves, lab, corridor = _partition(rng, size)
    rmap, runs, doors, members, corridor_room = _rooms_and_doors(rng, leaves, lab, corridor, size)
    areas = [float((rmap == k).sum()) * UNIT * UNIT for k in range(len(members))]
    kinds = _room_kinds(rng, areas, corridor_room, size)
    rooms = [
        Room(
            index=k,
            rects=tuple((x0 * UNIT, y0 * UNIT, x1 * UNIT, y1 * UNIT) for x0, y0, x1, y1 in members[k]),
            kind=kinds[k],
            floor_texture=(_FLOORS[kinds[k]], int(rng.integers(4))),
        )
        for k in range(len(members))
    ]
    height = float(rng.uniform(2.5, 3.0))
    wall_tex = ("plaster", int(rng.integers(4)))
    walls, gaps = _walls(rmap, doors, height, wall_tex)
    placer = _Placer(rmap, walls, gaps, rng)
    objects = _furnish(rng, rooms, _boundary_runs(rmap), placer, size)
    return HouseLayout(rooms=rooms, room_map=rmap, walls=walls, objects=objects, ceiling_height=height, wall_texture=wall_tex, doors=gaps)


def box_room(*, width: float, depth: float, height: float = 2.7) -> HouseLayout:
    """An empty rectangular room whose free floor is exactly [0, width] x [0, depth] metres.

    The walls stand outside that rectangle (their inner faces on its edges), so the floor area
    is ``width * depth``; used by area tests of the environment and the occupancy map.
    """
    if not (width >= 1.0 and depth >= 1.0):
        raise ValueError(f"a box room needs width and depth >= 1 m, got {width} x {depth}")
    cols, rows = int(round(width / UNIT)), int(round(depth / UNIT))
    w, d, t = cols * UNIT, rows * UNIT, WALL_T
    rmap = np.zeros((rows, cols), np.int32)
    rooms = [Room(index=0, rects=((0.0, 0.0, w, d),), kind="living", floor_texture=("wood", 0))]
    tex, rgba, hz = ("plaster", 0), (1.0, 1.0, 1.0, 1.0), height / 2
    walls = [
        Part("box", (-t / 2, d / 2, hz), (t / 2, d / 2 + t, hz), rgba, tex),
        Part("box", (w + t / 2, d / 2, hz), (t / 2, d / 2 + t, hz), rgba, tex),
        Part("box", (w / 2, -t / 2, hz), (w / 2, t / 2, hz), rgba, tex),
        Part("box", (w / 2, d + t / 2, hz), (w / 2, t / 2, hz), rgba, tex),
    ]
    return HouseLayout(rooms=rooms, room_map=rmap, walls=walls, objects=[], ceiling_height=height, wall_texture=tex)
