"""Furnishing of procedural houses: room types, their furniture, and where each piece goes.

Each room gets a type from its size (bathroom, kitchen, living room, bedroom, office, corridor)
and a seeded list of categories from :mod:`furniture`. Pieces are placed against walls (their
back to the wall) or free-standing, by rejection sampling on a 0.05 m raster that keeps door zones
free; a placement is also rejected when it would cut a door off from the rest of its room or wall
in more than 1 m^2 of free space for an agent of radius 0.25 m (checked in a window around the
room only, since walls separate rooms). Small objects stand on tables, desks and shelves.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from backends.pybullet.furniture import CATALOGUE, SMALL_ITEMS, Part, footprint, place_parts, sample_size
from backends.pybullet.layout import LINTEL_Z, RASTER, UNIT, WALL_T, PlacedObject, Room

_CLEARANCE = 0.25  # agent radius (m) the furniture placement keeps every room reachable for


_ROOM_CONTENTS: dict[str, list[tuple[str, float, int]]] = {
    # (category, probability of each try, tries)
    "bathroom": [
        ("toilet", 1.0, 1),
        ("sink", 1.0, 1),
        ("bathtub", 0.7, 1),
        ("washing_machine", 0.3, 1),
        ("box", 0.4, 1),
        ("plant", 0.2, 1),
    ],
    "kitchen": [
        ("fridge", 1.0, 1),
        ("counter", 1.0, 2),
        ("stove", 0.9, 1),
        ("sink", 0.6, 1),
        ("table", 0.8, 1),
        ("plant", 0.4, 1),
        ("box", 0.4, 2),
    ],
    "living": [
        ("sofa", 1.0, 1),
        ("tv_stand", 0.9, 1),
        ("coffee_table", 0.8, 1),
        ("armchair", 0.7, 2),
        ("shelf", 0.8, 2),
        ("plant", 0.7, 2),
        ("lamp", 0.7, 1),
        ("table", 0.4, 1),
        ("box", 0.4, 2),
    ],
    "bedroom": [
        ("bed", 1.0, 1),
        ("nightstand", 0.8, 2),
        ("wardrobe", 0.9, 1),
        ("dresser", 0.4, 1),
        ("desk", 0.4, 1),
        ("lamp", 0.5, 1),
        ("plant", 0.4, 1),
        ("box", 0.5, 2),
    ],
    "office": [
        ("desk", 1.0, 2),
        ("shelf", 0.9, 2),
        ("plant", 0.6, 1),
        ("lamp", 0.6, 1),
        ("box", 0.7, 2),
        ("armchair", 0.3, 1),
    ],
    "corridor": [("plant", 0.6, 2), ("shelf", 0.3, 1), ("box", 0.4, 1), ("lamp", 0.3, 1)],
}
FLOOR_TEXTURES = {
    "bathroom": "tile",
    "kitchen": "tile",
    "living": "wood",
    "bedroom": "carpet",
    "office": "wood",
    "corridor": "wood",
}


def room_kinds(rng, areas: list[float], corridor: int | None, size: str) -> list[str]:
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


class Placer:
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
            self._windows[room] = (
                max(rows.min() - m, 0),
                min(rows.max() + m + 1, h),
                max(cols.min() - m, 0),
                min(cols.max() + m + 1, w),
            )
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


def furnish(rng, rooms: list[Room], runs, placer: Placer, size: str) -> list[PlacedObject]:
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
                    if not placer.fits(room.index, x, y, hx, hy) or not placer.keeps_connected(
                        room.index, x, y, hx, hy
                    ):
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
