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

import numpy as np

from backends.pybullet.furnishing import FLOOR_TEXTURES, Placer, furnish, room_kinds
from backends.pybullet.furniture import Part
from backends.pybullet.layout import LINTEL_Z, UNIT, WALL_T, HouseLayout, Room

__all__ = ["generate_house", "box_room", "HouseLayout", "Room", "UNIT", "WALL_T", "LINTEL_Z"]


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
        corners = [
            i
            for i, (x0, y0, x1, y1) in enumerate(leaves)
            if (x0 == 0 or x1 == w) and (y0 == 0 or y1 == h) and leaves[i] != corridor
        ]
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

        def cfind(i, comp=comp):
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
        best = max(((r[3] - r[2], r) for r in runs if lonely in (r[4], r[5])), key=lambda t: t[0], default=None)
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
    members = {
        k: tuple(leaves[i] for i in range(n) if (lab == i).any() and index[find(i)] == k) for k in range(len(roots))
    }
    return rmap, runs, doors, members, (index.get(find(corridor_i)) if corridor_i >= 0 else None)


def _walls(rmap, doors, height, texture):
    """Wall boxes (with door gaps and lintels) along every run between different rooms / outside."""
    pieces: list[Part] = []
    gaps_out = []
    rgba = (1.0, 1.0, 1.0, 1.0)
    for orient, line, s, t, _a, _b in _boundary_runs(rmap):
        pos = line * UNIT
        start, end = s * UNIT, t * UNIT
        gaps = sorted(doors.get((orient, line, s), []))
        cuts = [start - WALL_T / 2] + [g for gap in gaps for g in gap] + [end + WALL_T / 2]
        for lo, hi in zip(cuts[0::2], cuts[1::2]):
            if hi - lo > 1e-6:
                pieces.append(_wall_box(orient, pos, lo, hi, 0.0, height, rgba, texture))
        for lo, hi in gaps:
            pieces.append(_wall_box(orient, pos, lo, hi, LINTEL_Z, height, rgba, texture))
            gaps_out.append(
                (pos - WALL_T / 2, lo, pos + WALL_T / 2, hi)
                if orient == "v"
                else (lo, pos - WALL_T / 2, hi, pos + WALL_T / 2)
            )
    return pieces, gaps_out


def _wall_box(orient, pos, lo, hi, z0, z1, rgba, texture) -> Part:
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    zc, hz = (z0 + z1) / 2, (z1 - z0) / 2
    if orient == "v":
        return Part("box", (pos, mid, zc), (WALL_T / 2, half, hz), rgba, texture)
    return Part("box", (mid, pos, zc), (half, WALL_T / 2, hz), rgba, texture)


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
    kinds = room_kinds(rng, areas, corridor_room, size)
    rooms = [
        Room(
            index=k,
            rects=tuple((x0 * UNIT, y0 * UNIT, x1 * UNIT, y1 * UNIT) for x0, y0, x1, y1 in members[k]),
            kind=kinds[k],
            floor_texture=(FLOOR_TEXTURES[kinds[k]], int(rng.integers(4))),
        )
        for k in range(len(members))
    ]
    height = float(rng.uniform(2.5, 3.0))
    wall_tex = ("plaster", int(rng.integers(4)))
    walls, gaps = _walls(rmap, doors, height, wall_tex)
    placer = Placer(rmap, walls, gaps, rng)
    objects = furnish(rng, rooms, _boundary_runs(rmap), placer, size)
    return HouseLayout(
        rooms=rooms,
        room_map=rmap,
        walls=walls,
        objects=objects,
        ceiling_height=height,
        wall_texture=wall_tex,
        doors=gaps,
    )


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
