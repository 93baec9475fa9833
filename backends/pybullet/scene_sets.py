"""Named scene sets of the PyBullet backend and the parsing of their scene ids.

* ``procedural-small/<split>-NNN``: AVD-like flats (20-60 m^2, cluttered); 40 train / 10 val / 10 test.
* ``procedural-large/<split>-NNN``: MP3D-like houses (100-300 m^2, open); 30 train / 5 val / 10 test.
* ``procedural-box/<W>x<D>``: an empty box room with free floor W x D metres (tests, sanity checks).
* ``mesh:/abs/path/scan.glb``: a mesh scan (``.glb``, ``.gltf``, ``.obj``, ``.ply``).

A procedural scene's seed is derived from its id with CRC-32 (stable across processes and Python
versions, unlike ``hash``), so the same id always builds the same house.
"""

from __future__ import annotations

import difflib
import math
import re
import zlib
from dataclasses import dataclass

from core.errors import UnknownComponent

SPLITS = ("train", "val", "test")
SCENE_SETS: dict[str, dict[str, int]] = {
    "procedural-small": {"train": 40, "val": 10, "test": 10},
    "procedural-large": {"train": 30, "val": 5, "test": 10},
}
_SIZES = {"procedural-small": "small", "procedural-large": "large"}
BOX_SET = "procedural-box"
MESH_PREFIX = "mesh:"


@dataclass(frozen=True)
class SceneRef:
    """A parsed scene id: ``kind`` is ``procedural``, ``box`` or ``mesh``."""

    scene_id: str
    kind: str
    size: str = ""  # procedural: small / large
    seed: int = 0
    box: tuple[float, float] = (0.0, 0.0)
    path: str = ""
    mesh_scale: float | None = None  # per-scene settings of a mesh id (``?mesh_scale=...``)
    mesh_up_axis: str | None = None


def check_scene_set(scene_set: str) -> None:
    """UnknownComponent (with close names) unless ``scene_set`` is a named set."""
    if scene_set not in SCENE_SETS:
        raise UnknownComponent(_unknown("scene set", scene_set, list(SCENE_SETS)))


def scene_ids(*, scene_set: str, split: str) -> list[str]:
    check_scene_set(scene_set)
    if split not in SPLITS:
        raise UnknownComponent(_unknown("split", split, list(SPLITS)))
    return [f"{scene_set}/{split}-{i:03d}" for i in range(SCENE_SETS[scene_set][split])]


MESH_SETTINGS = ("mesh_scale", "mesh_up_axis")


def _mesh_settings(scene_id: str, query: str) -> dict:
    """Per-scene ``mesh_scale`` / ``mesh_up_axis`` of ``mesh:/scan.obj?mesh_scale=0.01&mesh_up_axis=z``
    (they override the backend options, so one experiment can mix scans)."""
    out: dict = {}
    for item in filter(None, query.split("&")):
        key, _, value = item.partition("=")
        if key not in MESH_SETTINGS:
            raise UnknownComponent(
                f"pybullet scene id {scene_id!r}: unknown scene setting {key!r}; allowed: {', '.join(MESH_SETTINGS)}"
            )
        if key == "mesh_up_axis":
            if value not in ("auto", "y", "z"):
                raise UnknownComponent(
                    f"pybullet scene id {scene_id!r}: mesh_up_axis must be 'auto', 'y' or 'z', got {value!r}"
                )
            out[key] = value
        else:
            try:
                scale = float(value)
            except ValueError:
                scale = math.nan
            if not (math.isfinite(scale) and scale > 0):
                raise UnknownComponent(
                    f"pybullet scene id {scene_id!r}: mesh_scale must be a positive number, got {value!r}"
                )
            out[key] = scale
    return out


def parse_scene_id(scene_id: str) -> SceneRef:
    """Parse and validate a scene id; unknown sets, splits or indices raise UnknownComponent."""
    if not isinstance(scene_id, str):
        raise UnknownComponent(f"pybullet scene id must be a string, got {type(scene_id).__name__}")
    if scene_id.startswith(MESH_PREFIX):
        path, _, query = scene_id[len(MESH_PREFIX) :].partition("?")
        return SceneRef(scene_id=scene_id, kind="mesh", path=path, **_mesh_settings(scene_id, query))
    set_name, _, rest = scene_id.partition("/")
    if set_name == BOX_SET:
        m = re.fullmatch(r"(\d+(?:\.\d+)?)x(\d+(?:\.\d+)?)", rest)
        if not m or float(m.group(1)) < 1.0 or float(m.group(2)) < 1.0:
            raise UnknownComponent(
                f"pybullet scene id {scene_id!r}: a box room is 'procedural-box/<W>x<D>' with W, D >= 1 metres, e.g. 'procedural-box/5x4'"
            )
        return SceneRef(scene_id=scene_id, kind="box", box=(float(m.group(1)), float(m.group(2))))
    if set_name not in SCENE_SETS:
        known = list(SCENE_SETS) + [BOX_SET, "mesh:/abs/path.glb"]
        raise UnknownComponent(_unknown("scene set", set_name, known, whole=scene_id))
    m = re.fullmatch(r"(train|val|test)-(\d{3})", rest)
    valid = [f"{set_name}/{s}-{i:03d}" for s in SPLITS for i in range(SCENE_SETS[set_name][s])]
    if not m or int(m.group(2)) >= SCENE_SETS[set_name][m.group(1)]:
        ranges = "; ".join(f"{s}-000 .. {s}-{n - 1:03d}" for s, n in SCENE_SETS[set_name].items())
        raise UnknownComponent(_unknown("scene", scene_id, valid) + f" ({set_name} has {ranges})")
    seed = zlib.crc32(scene_id.encode("utf-8"))
    return SceneRef(scene_id=scene_id, kind="procedural", size=_SIZES[set_name], seed=seed)


def _unknown(what: str, name: str, known: list[str], whole: str | None = None) -> str:
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    shown = ", ".join(known[:6]) + (", ..." if len(known) > 6 else "")
    subject = f"{whole!r} (scene set {name!r})" if whole else repr(name)
    return f"pybullet backend: unknown {what} {subject}{hint} Known: {shown}"
