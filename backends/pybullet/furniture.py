"""The furniture catalogue of the procedural houses: categories, realistic sizes and their parts.

Each category is a function that, given a size drawn from its realistic range, returns the
object's *parts* (boxes and vertical cylinders, the primitives PyBullet renders quickly) in the
object's local frame: origin at the centre of the footprint on the floor, the object's back
against ``+y`` (so wall-anchored objects are rotated to put ``+y`` on the wall). Rotations are
multiples of 90 degrees, which keeps every part axis-aligned in the world and lets the
navigability raster be exact.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Color = tuple[float, float, float, float]


@dataclass(frozen=True)
class Part:
    """One primitive: ``shape`` is ``box`` (half extents) or ``cylinder`` (radius, radius, half height).

    ``texture`` is a ``(kind, variant)`` of :mod:`backends.pybullet.textures` or None.
    """

    shape: str
    center: tuple[float, float, float]
    half: tuple[float, float, float]
    rgba: Color
    texture: tuple[str, int] | None = None

    def zmin(self) -> float:
        return self.center[2] - self.half[2]

    def zmax(self) -> float:
        return self.center[2] + self.half[2]


@dataclass(frozen=True)
class CategorySpec:
    """A furniture category: its size range (w, d, h in metres), whether it stands against a wall,
    whether small objects may be put on it, and the parts builder."""

    name: str
    size_lo: tuple[float, float, float]
    size_hi: tuple[float, float, float]
    against_wall: bool
    build: Callable[[tuple[float, float, float], np.random.Generator], list[Part]]
    surface: bool = False


def _box(x, y, z, hx, hy, hz, rgba, texture=None) -> Part:
    return Part("box", (x, y, z), (hx, hy, hz), rgba, texture)


def _cyl(x, y, z, r, hz, rgba) -> Part:
    return Part("cylinder", (x, y, z), (r, r, hz), rgba)


def _tone(rng: np.random.Generator, base: tuple[float, float, float], jitter: float = 0.08) -> Color:
    c = np.clip(np.asarray(base) + rng.uniform(-jitter, jitter, 3), 0.05, 1.0)
    return (float(c[0]), float(c[1]), float(c[2]), 1.0)


def _wood(rng) -> tuple[Color, tuple[str, int]]:
    return _tone(rng, (0.9, 0.85, 0.8), 0.05), ("wood", int(rng.integers(4)))


def _legs(w, d, h, r, rgba) -> list[Part]:
    ox, oy = w / 2 - r * 1.5, d / 2 - r * 1.5
    # square legs: a box is 12 triangles, a TinyRenderer cylinder over a hundred
    return [_box(sx * ox, sy * oy, h / 2, r, r, h / 2, rgba) for sx in (-1, 1) for sy in (-1, 1)]


def _bed(size, rng):
    w, d, h = size
    wood, tex = _wood(rng)
    sheet = _tone(rng, (0.85, 0.85, 0.9))
    return [
        _box(0, 0, 0.15, w / 2, d / 2, 0.15, wood, tex),
        _box(0, -0.05, 0.3 + (h - 0.3) / 2, w / 2 - 0.03, d / 2 - 0.08, (h - 0.3) / 2, sheet),
        _box(0, d / 2 - 0.04, 0.5, w / 2, 0.04, 0.5, wood, tex),
        _box(0, d / 2 - 0.3, h + 0.06, w / 2 - 0.2, 0.18, 0.06, _tone(rng, (0.95, 0.95, 0.95), 0.03)),
    ]


def _sofa(size, rng):
    w, d, h = size
    fabric = _tone(rng, (0.35, 0.4, 0.5), 0.2)
    return [
        _box(0, -0.05, 0.22, w / 2, d / 2 - 0.05, 0.22, fabric),
        _box(0, d / 2 - 0.1, h / 2, w / 2, 0.1, h / 2, fabric),
        _box(-w / 2 + 0.1, 0, 0.32, 0.1, d / 2, 0.32, fabric),
        _box(w / 2 - 0.1, 0, 0.32, 0.1, d / 2, 0.32, fabric),
    ]


def _table(size, rng):
    w, d, h = size
    wood, tex = _wood(rng)
    return [_box(0, 0, h - 0.02, w / 2, d / 2, 0.02, wood, tex)] + _legs(w, d, h - 0.04, 0.025, wood)


def _chair(size, rng):
    w, d, h = size
    col = _tone(rng, (0.5, 0.35, 0.2), 0.15)
    return [
        _box(0, 0, 0.45, w / 2, d / 2, 0.02, col),
        _box(0, d / 2 - 0.02, 0.45 + (h - 0.45) / 2, w / 2, 0.02, (h - 0.45) / 2, col),
    ] + _legs(w, d, 0.43, 0.015, col)


def _cabinet(size, rng, color=None, textured=True):
    w, d, h = size
    col, tex = _wood(rng) if textured else (color or _tone(rng, (0.9, 0.9, 0.9), 0.05), None)
    return [_box(0, 0, h / 2, w / 2, d / 2, h / 2, col, tex)]


def _shelf(size, rng):
    w, d, h = size
    wood, tex = _wood(rng)
    parts = [
        _box(-w / 2 + 0.015, 0, h / 2, 0.015, d / 2, h / 2, wood, tex),
        _box(w / 2 - 0.015, 0, h / 2, 0.015, d / 2, h / 2, wood, tex),
    ]
    parts.append(_box(0, d / 2 - 0.01, h / 2, w / 2, 0.01, h / 2, wood, tex))
    for z in np.linspace(0.02, h - 0.02, 5):
        parts.append(_box(0, 0, float(z), w / 2, d / 2, 0.015, wood, tex))
    return parts


def _tv(size, rng):
    w, d, h = size  # a wall-mounted-height screen on a foot, standing on the tv stand
    return [
        _box(0, 0, 0.03, 0.15, 0.08, 0.03, (0.1, 0.1, 0.1, 1.0)),
        _box(0, 0, 0.06 + h / 2, w / 2, d / 2, h / 2, (0.05, 0.05, 0.07, 1.0)),
    ]


def _fridge(size, rng):
    w, d, h = size
    col = _tone(rng, (0.9, 0.9, 0.92), 0.05)
    return [
        _box(0, 0, h / 2, w / 2, d / 2, h / 2, col),
        _box(-w / 2 + 0.08, -d / 2 - 0.02, h * 0.7, 0.015, 0.02, 0.2, (0.6, 0.6, 0.6, 1.0)),
    ]


def _toilet(size, rng):
    w, d, h = size
    white = (0.95, 0.95, 0.95, 1.0)
    return [_box(0, d / 2 - 0.1, h - 0.2, w / 2, 0.1, 0.2, white), _cyl(0, -0.05, 0.2, w / 2 - 0.02, 0.2, white)]


def _bathtub(size, rng):
    w, d, h = size
    white = (0.96, 0.96, 0.97, 1.0)
    t = 0.06
    return [
        _box(0, 0, 0.05, w / 2, d / 2, 0.05, white),
        _box(-w / 2 + t / 2, 0, h / 2, t / 2, d / 2, h / 2, white),
        _box(w / 2 - t / 2, 0, h / 2, t / 2, d / 2, h / 2, white),
        _box(0, -d / 2 + t / 2, h / 2, w / 2, t / 2, h / 2, white),
        _box(0, d / 2 - t / 2, h / 2, w / 2, t / 2, h / 2, white),
    ]


def _sink(size, rng):
    w, d, h = size
    return [
        _box(0, 0, (h - 0.15) / 2, w / 2, d / 2, (h - 0.15) / 2, _tone(rng, (0.8, 0.75, 0.7))),
        _box(0, 0, h - 0.075, w / 2, d / 2, 0.075, (0.97, 0.97, 0.97, 1.0)),
        _box(0, d / 2 - 0.06, h + 0.1, 0.015, 0.015, 0.1, (0.7, 0.7, 0.72, 1.0)),
    ]


def _plant(size, rng):
    w, d, h = size
    pot = _tone(rng, (0.6, 0.35, 0.25))
    leaves = _tone(rng, (0.2, 0.5, 0.2), 0.1)
    pot_h = min(0.4, h * 0.35)
    return [
        _cyl(0, 0, pot_h / 2, w / 2 * 0.6, pot_h / 2, pot),
        _cyl(0, 0, pot_h + (h - pot_h) / 2, w / 2, (h - pot_h) / 2, leaves),
    ]


def _lamp(size, rng):
    w, d, h = size
    metal = (0.3, 0.3, 0.32, 1.0)
    shade = _tone(rng, (0.95, 0.9, 0.75), 0.05)
    return [
        _cyl(0, 0, 0.015, 0.15, 0.015, metal),
        _box(0, 0, (h - 0.3) / 2, 0.015, 0.015, (h - 0.3) / 2, metal),
        _cyl(0, 0, h - 0.15, w / 2, 0.15, shade),
    ]


def _box_item(size, rng):
    w, d, h = size
    return [_box(0, 0, h / 2, w / 2, d / 2, h / 2, _tone(rng, (0.7, 0.55, 0.35), 0.1))]


def _counter(size, rng):
    w, d, h = size
    return [
        _box(0, 0, (h - 0.04) / 2, w / 2, d / 2, (h - 0.04) / 2, _tone(rng, (0.85, 0.85, 0.8))),
        _box(0, 0, h - 0.02, w / 2 + 0.01, d / 2 + 0.01, 0.02, _tone(rng, (0.3, 0.3, 0.3), 0.1)),
    ]


def _stove(size, rng):
    w, d, h = size
    parts = [_box(0, 0, h / 2, w / 2, d / 2, h / 2, (0.2, 0.2, 0.22, 1.0))]
    parts += [
        _box(sx * w / 4, sy * d / 4, h + 0.005, 0.08, 0.08, 0.005, (0.05, 0.05, 0.05, 1.0))
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    return parts


def _armchair(size, rng):
    return _sofa(size, rng)


def _washing_machine(size, rng):
    w, d, h = size
    return [
        _box(0, 0, h / 2, w / 2, d / 2, h / 2, (0.93, 0.93, 0.95, 1.0)),
        _box(0, -d / 2 - 0.01, h * 0.45, 0.17, 0.01, 0.17, (0.3, 0.35, 0.4, 1.0)),
    ]


def _vase(size, rng):
    w, d, h = size
    return [_cyl(0, 0, h / 2, w / 2, h / 2, _tone(rng, (0.3, 0.4, 0.7), 0.25))]


def _book(size, rng):
    w, d, h = size
    return [_box(0, 0, h / 2, w / 2, d / 2, h / 2, _tone(rng, (0.6, 0.2, 0.2), 0.3))]


def _laptop(size, rng):
    w, d, h = size
    grey = (0.25, 0.25, 0.28, 1.0)
    return [_box(0, 0, 0.01, w / 2, d / 2, 0.01, grey), _box(0, d / 2 - 0.01, 0.02 + h / 2, w / 2, 0.01, h / 2, grey)]


def _wood_cabinet(size, rng):
    return _cabinet(size, rng)


CATALOGUE: dict[str, CategorySpec] = {
    spec.name: spec
    for spec in [
        CategorySpec("bed", (1.4, 1.95, 0.5), (1.8, 2.1, 0.6), True, _bed),
        CategorySpec("sofa", (1.7, 0.85, 0.8), (2.3, 0.95, 0.9), True, _sofa),
        CategorySpec("armchair", (0.75, 0.75, 0.8), (0.9, 0.85, 0.95), False, _armchair),
        CategorySpec("table", (1.1, 0.75, 0.73), (1.8, 1.0, 0.77), False, _table, surface=True),
        CategorySpec("coffee_table", (0.9, 0.5, 0.4), (1.2, 0.65, 0.47), False, _table, surface=True),
        CategorySpec("chair", (0.42, 0.42, 0.85), (0.5, 0.5, 0.95), False, _chair),
        CategorySpec("desk", (1.1, 0.55, 0.73), (1.5, 0.75, 0.77), True, _table, surface=True),
        CategorySpec("wardrobe", (0.9, 0.55, 1.9), (2.0, 0.65, 2.2), True, _wood_cabinet),
        CategorySpec("shelf", (0.7, 0.28, 1.6), (1.2, 0.4, 2.0), True, _shelf),
        CategorySpec("tv_stand", (1.2, 0.38, 0.45), (1.8, 0.45, 0.55), True, _wood_cabinet, surface=True),
        CategorySpec("tv", (0.9, 0.06, 0.5), (1.4, 0.08, 0.8), False, _tv),
        CategorySpec("fridge", (0.6, 0.62, 1.7), (0.75, 0.7, 1.9), True, _fridge),
        CategorySpec("counter", (1.2, 0.6, 0.88), (2.6, 0.62, 0.92), True, _counter, surface=True),
        CategorySpec("stove", (0.58, 0.6, 0.88), (0.62, 0.62, 0.92), True, _stove),
        CategorySpec("toilet", (0.38, 0.62, 0.72), (0.42, 0.7, 0.8), True, _toilet),
        CategorySpec("bathtub", (0.7, 1.5, 0.5), (0.8, 1.75, 0.6), True, _bathtub),
        CategorySpec("sink", (0.45, 0.42, 0.82), (0.65, 0.5, 0.9), True, _sink),
        CategorySpec("washing_machine", (0.58, 0.58, 0.84), (0.62, 0.62, 0.87), True, _washing_machine),
        CategorySpec("nightstand", (0.4, 0.35, 0.5), (0.5, 0.45, 0.6), True, _wood_cabinet, surface=True),
        CategorySpec("dresser", (0.9, 0.45, 0.8), (1.4, 0.55, 1.0), True, _wood_cabinet, surface=True),
        CategorySpec("plant", (0.35, 0.35, 0.6), (0.6, 0.6, 1.6), False, _plant),
        CategorySpec("lamp", (0.3, 0.3, 1.4), (0.45, 0.45, 1.8), False, _lamp),
        CategorySpec("box", (0.3, 0.3, 0.25), (0.6, 0.5, 0.5), False, _box_item),
        CategorySpec("vase", (0.1, 0.1, 0.2), (0.18, 0.18, 0.4), False, _vase),
        CategorySpec("book", (0.15, 0.22, 0.03), (0.22, 0.3, 0.06), False, _book),
        CategorySpec("laptop", (0.3, 0.22, 0.2), (0.36, 0.25, 0.24), False, _laptop),
    ]
}

SMALL_ITEMS = ("vase", "book", "laptop", "box")  # may stand on a surface (table, desk, ...)


def sample_size(spec: CategorySpec, rng: np.random.Generator) -> tuple[float, float, float]:
    lo, hi = np.asarray(spec.size_lo), np.asarray(spec.size_hi)
    s = lo + rng.random(3) * (hi - lo)
    if spec.name in ("plant", "lamp", "vase"):  # round footprints
        s[1] = s[0]
    return (float(s[0]), float(s[1]), float(s[2]))


def place_parts(parts: list[Part], *, x: float, y: float, z: float, quarter_turns: int) -> list[Part]:
    """Rotate local parts by ``quarter_turns`` x 90 deg CCW and move them to (x, y, z)."""
    k = quarter_turns % 4
    out = []
    for p in parts:
        lx, ly, lz = p.center
        hx, hy, hz = p.half
        rx, ry = [(lx, ly), (-ly, lx), (-lx, -ly), (ly, -lx)][k]
        if k % 2:
            hx, hy = hy, hx
        out.append(Part(p.shape, (x + rx, y + ry, z + lz), (hx, hy, hz), p.rgba, p.texture))
    return out


def footprint(size: tuple[float, float, float], quarter_turns: int) -> tuple[float, float]:
    """World half extents (x, y) of an object of local ``size`` after rotation."""
    w, d, _ = size
    return (d / 2, w / 2) if quarter_turns % 2 else (w / 2, d / 2)
