"""Writes small synthetic scenes in the exact Active Vision Dataset folder layout.

The real AVD cannot be downloaded at run time, so tests (and anyone checking the loader) use
this: nodes on the floor, 12 views each joined by ``rotate_ccw``/``rotate_cw`` links, translate
links between aligned neighbours, flat-colour JPGs (red = node, green = view), uint16 millimetre
depth PNGs, ``annotations.json`` boxes, a COLMAP ``cameras.txt`` and ``image_structs.mat``
written with ``scipy.io.savemat`` as a MATLAB struct array. World frame as in AVD: Y along
gravity, floor plane X/Z, positions in units of ``1/scale`` millimetres.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import scipy.io

FIELDS = (
    "image_name",
    "t",
    "R",
    "world_pos",
    "direction",
    "quat",
    "scaled_world_pos",
    "image_id",
    "camera_id",
    "cluster_id",
    "rotate_cw",
    "rotate_ccw",
    "translate_forward",
    "translate_backward",
    "translate_right",
    "translate_left",
)


def image_name(node: int, view: int, *, home: int = 1, scan: int = 1) -> str:
    """AVD-style 15-digit name: type, home, scan, image index, '01' (RGB)."""
    return f"0{home:03d}{scan}{node * 12 + view:08d}01.jpg"


def view_colour(node: int, view: int) -> tuple[int, int, int]:
    """The flat RGB colour of a synthetic view (kept far from JPEG quantisation limits)."""
    return (20 + 10 * (node % 20), 20 + 15 * view, 128)


def view_depth_mm(node: int, view: int) -> int:
    return 1000 + 100 * view + 10 * (node % 10)


def write_synthetic_avd_scene(
    *,
    folder: str | Path,
    nodes_xz: list[tuple[float, float]],
    spacing: float = 0.3,
    size: tuple[int, int] = (64, 36),
    hfov_deg: float = 90.0,
    scale: float = 500.0,
    views_per_node: int = 12,
    boxes: dict[tuple[int, int], list[list[float]]] | None = None,
    skip_files: tuple[str, ...] = (),
    drop_fields: tuple[str, ...] = (),
) -> Path:
    """Write a scene; ``nodes_xz`` in metres; translate links join nodes ``spacing`` apart along a view.

    ``boxes[(node, view)]`` are AVD rows ``[x1, y1, x2, y2, instance_id, difficulty]`` in native
    pixels. ``skip_files`` / ``drop_fields`` make deliberately broken scenes for error tests.
    """
    folder = Path(folder)
    (folder / "jpg_rgb").mkdir(parents=True, exist_ok=True)
    (folder / "high_res_depth").mkdir(parents=True, exist_ok=True)
    w, h = size
    fx = (w / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    units = 1000.0 / scale  # world units per metre
    pos = np.asarray(nodes_xz, dtype=np.float64)
    step = 2.0 * math.pi / views_per_node
    records, annotations = [], {}
    for n, (x, z) in enumerate(pos):
        for v in range(views_per_node):
            theta = v * step
            name = image_name(n, v)
            links = {"translate_forward": "", "translate_backward": ""}
            for key, sign in (("translate_forward", 1.0), ("translate_backward", -1.0)):
                target = pos[n] + sign * spacing * np.array([math.cos(theta), math.sin(theta)])
                hit = np.flatnonzero(np.linalg.norm(pos - target, axis=1) < 0.05 * spacing)
                if hit.size:
                    links[key] = image_name(int(hit[0]), v)
            rec = {
                "image_name": name,
                "t": np.zeros((3, 1)),
                "R": np.eye(3),
                "world_pos": np.array([[x * units], [-1.25 * units], [z * units]]),
                "direction": np.array([[math.cos(theta)], [0.0], [math.sin(theta)]]),
                "quat": np.zeros((4, 1)),
                "scaled_world_pos": np.array([[x * 1000], [-1250.0], [z * 1000]]),
                "image_id": float(n * views_per_node + v),
                "camera_id": 1.0,
                "cluster_id": float(n),
                "rotate_ccw": image_name(n, (v + 1) % views_per_node),
                "rotate_cw": image_name(n, (v - 1) % views_per_node),
                "translate_right": "",
                "translate_left": "",
                **links,
            }
            records.append(rec)
            bgr = np.zeros((h, w, 3), np.uint8)
            bgr[:] = view_colour(n, v)[::-1]
            cv2.imwrite(str(folder / "jpg_rgb" / name), bgr, [cv2.IMWRITE_JPEG_QUALITY, 95])
            depth = np.full((h, w), view_depth_mm(n, v), np.uint16)
            depth[: h // 8, : w // 8] = 0  # a corner without readings, as on real Kinect frames
            cv2.imwrite(str(folder / "high_res_depth" / (name[:-6] + "03.png")), depth)
            annotations[name] = {"bounding_boxes": (boxes or {}).get((n, v), [])}
    fields = [f for f in FIELDS if f not in drop_fields]
    structs = np.empty((1, len(records)), dtype=[(f, object) for f in fields])
    for i, rec in enumerate(records):
        for f in fields:
            structs[0, i][f] = rec[f]
    scipy.io.savemat(str(folder / "image_structs.mat"), {"image_structs": structs, "scale": np.array([[scale]])})
    (folder / "annotations.json").write_text(json.dumps(annotations))
    (folder / "cameras.txt").write_text(
        "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        f"# Number of cameras: 1\n1 OPENCV {w} {h} {fx} {fx} {(w - 1) / 2} {(h - 1) / 2} 0 0 0 0\n"
    )
    for rel in skip_files:
        target = folder / rel
        if target.is_dir():
            for p in target.iterdir():
                p.unlink()
            target.rmdir()
        else:
            target.unlink()
    return folder
