"""Procedural surface textures for the PyBullet houses: wood, tile, carpet and plaster.

Textures are made with numpy from a seed (value noise at several octaves, grain and grout
patterns), written once as PNG files into a cache folder and loaded with ``loadTexture``; nothing
is downloaded. The cache key includes the kind, the variant and a version number, so changing a
generator never silently reuses stale files.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

TEXTURE_KINDS = ("wood", "tile", "carpet", "plaster")
_SIZE = 128
_VERSION = 1
_VARIANTS = 4


def default_cache_dir() -> Path:
    """``$EXPLORE_CACHE_DIR/textures`` or ``~/.cache/explore-bench/textures``."""
    root = os.environ.get("EXPLORE_CACHE_DIR")
    base = Path(root) if root else Path.home() / ".cache" / "explore-bench"
    return base / "textures"


def _value_noise(rng: np.random.Generator, size: int, octaves: int) -> np.ndarray:
    """Smooth tileable noise in [0, 1]: bicubic-upsampled random lattices summed over octaves."""
    out = np.zeros((size, size), np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        cells = 2 ** (o + 2)
        lattice = rng.random((cells, cells)).astype(np.float32)
        # wrap-pad so the upsampled noise tiles seamlessly (UVs repeat across walls and floors)
        padded = np.pad(lattice, 2, mode="wrap")
        scale = size / cells
        big = cv2.resize(padded, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
        off = int(round(2 * scale))
        out += amp * big[off : off + size, off : off + size]
        total += amp
        amp *= 0.5
    out /= total
    return np.clip((out - out.min()) / max(float(np.ptp(out)), 1e-6), 0.0, 1.0)


def make_texture(*, kind: str, variant: int, size: int = _SIZE) -> np.ndarray:
    """An RGB uint8 (size, size, 3) texture of ``kind`` (one of TEXTURE_KINDS)."""
    rng = np.random.default_rng([_VERSION, TEXTURE_KINDS.index(kind), variant])
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size
    if kind == "wood":
        base = np.array([[150, 100, 60], [180, 130, 80], [120, 80, 50], [200, 160, 110]][variant % 4], np.float32)
        noise = _value_noise(rng, size, 4)
        grain = 0.5 + 0.5 * np.sin(2 * np.pi * (xx * 24 + 3.0 * noise))
        planks = ((yy * 6).astype(int) % 2).astype(np.float32)
        shade = 0.75 + 0.2 * grain + 0.08 * planks - 0.1 * (np.abs(((yy * 6) % 1) - 0.5) > 0.47)
    elif kind == "tile":
        base = np.array([[220, 220, 215], [190, 205, 215], [215, 200, 180], [170, 170, 175]][variant % 4], np.float32)
        noise = _value_noise(rng, size, 3)
        grout = (np.minimum((xx * 4) % 1, (yy * 4) % 1) < 0.04).astype(np.float32)
        shade = 0.92 + 0.08 * noise - 0.35 * grout
    elif kind == "carpet":
        base = np.array([[140, 60, 60], [70, 90, 130], [110, 120, 90], [150, 140, 120]][variant % 4], np.float32)
        fine = rng.random((size, size)).astype(np.float32)
        shade = 0.7 + 0.2 * _value_noise(rng, size, 5) + 0.1 * fine
    elif kind == "plaster":
        base = np.array([[235, 230, 220], [220, 225, 230], [230, 220, 200], [210, 215, 205]][variant % 4], np.float32)
        shade = 0.85 + 0.15 * _value_noise(rng, size, 5)
    else:
        raise ValueError(f"texture kind must be one of {TEXTURE_KINDS}, got {kind!r}")
    rgb = np.clip(base[None, None, :] * shade[..., None], 0, 255).astype(np.uint8)
    return rgb


def texture_path(*, kind: str, variant: int, cache_dir: Path | None = None) -> Path:
    """Path of the cached PNG for ``(kind, variant)``, writing it first if missing.

    The write goes through a temporary file and ``os.replace`` so parallel workers never read a
    half-written image.
    """
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = folder / f"{kind}-{variant % _VARIANTS}-v{_VERSION}.png"
    if not path.exists():
        folder.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.png")
        # OpenCV writes BGR; PyBullet reads the PNG as RGB
        cv2.imwrite(str(tmp), make_texture(kind=kind, variant=variant)[..., ::-1])
        os.replace(tmp, path)
    return path
