"""Loader of real Active Vision Dataset scans (``avd:/path/Home_001_1``) into the graph cache.

Reads one scene folder in the dataset's own layout:

* ``image_structs.mat`` (``scipy.io.loadmat``): ``scale`` (world units to millimetres) and the
  struct array ``image_structs`` with, per image, ``image_name``, ``world_pos``, ``direction`` and
  the neighbour links ``rotate_ccw``, ``rotate_cw``, ``translate_forward``, ``translate_backward``
  (``translate_left``/``translate_right`` used when present) naming other images;
* ``jpg_rgb/<name>.jpg`` (``cv2.imread``), ``high_res_depth/<name with 01.jpg -> 03.png>``
  (uint16 millimetres, 0 = no reading);
* ``annotations.json``: per image, ``bounding_boxes`` rows ``[x1, y1, x2, y2, instance_id, difficulty]``;
* ``cameras.txt``: COLMAP-style ``CAMERA_ID MODEL WIDTH HEIGHT fx fy cx cy ...`` (first data line).

Nodes are the rings of images joined by ``rotate_ccw`` (each must hold exactly 12 views, ordered
CCW); the node position is the mean of its views' ``world_pos`` times ``scale`` (mm -> m); edges
join nodes linked by any translate link. AVD's world has Y pointing along gravity, so the floor
plane is X/Z: ExploreBench x = X and y = +-Z, the sign chosen per scene so that ``rotate_ccw``
increases the heading (CCW in a z-up frame); heading = atan2(y-component, x-component) of
``direction``. Images are centre-cropped to the camera's aspect ratio and resized to its size; the
crop's field of view (from ``cameras.txt``) must be the camera's within 2 degrees, else every load
is refused with the ``env.hfov`` to set. Boxes follow the same transform. A truncated JPEG and a
translate link naming an image missing from ``image_structs.mat`` are errors naming the file. Disconnected graphs keep their largest component with a warning. The split is the one of
the exploring-exploration codebase (20 scans: 12 train, 3 val, 5 test).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from backends.graph.cache import CacheWriter
from backends.graph.lattice import keep_largest_component
from backends.graph.viewgraph import ViewGraph, wrap_angle
from core.errors import SceneLoadError
from core.navgrid import NavGrid
from core.types import CameraSpec, SceneObject

AVD_SCENES = (
    "Home_001_1",
    "Home_001_2",
    "Home_002_1",
    "Home_003_1",
    "Home_003_2",
    "Home_004_1",
    "Home_004_2",
    "Home_005_1",
    "Home_005_2",
    "Home_006_1",
    "Home_008_1",
    "Home_014_1",
    "Home_014_2",
    "Office_001_1",
    "Home_007_1",
    "Home_010_1",
    "Home_011_1",
    "Home_013_1",
    "Home_015_1",
    "Home_016_1",
)
# Indices into AVD_SCENES used by the exploring-exploration codebase (gym-avd _define_environment_splits).
_SPLIT_INDICES = {"train": (2, 3, 4, 5, 6, 7, 8, 9, 12, 13, 18, 19), "val": (11, 16, 17), "test": (0, 1, 10, 14, 15)}
AVD_SPLITS = {split: tuple(AVD_SCENES[i] for i in idx) for split, idx in _SPLIT_INDICES.items()}

REQUIRED_FIELDS = (
    "image_name",
    "world_pos",
    "direction",
    "rotate_ccw",
    "rotate_cw",
    "translate_forward",
    "translate_backward",
)
TRANSLATE_LINKS = ("translate_forward", "translate_backward", "translate_left", "translate_right")
VIEWS_PER_NODE = 12
NAV_RADIUS_M = 0.15  # half the node spacing: the floor the robot's stops stand for
NAV_CELL_M = 0.05


def _text(value: Any) -> str:
    """A MATLAB char field as a Python string; empty or numeric (no link) fields give ''."""
    a = np.asarray(value)
    if a.dtype == object:
        a = np.asarray(a.ravel()[0]) if a.size else np.asarray("")
    if a.size == 0 or a.dtype.kind not in "US":
        return ""
    return str(a.ravel()[0]).strip()


def _vector(value: Any, *, field: str, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64).ravel()
    if a.shape != (3,) or not np.isfinite(a).all():
        raise SceneLoadError(
            f"AVD image_structs.mat: field {field} of image {name} must hold 3 finite numbers, got {a}"
        )
    return a


def read_image_structs(path: Path) -> tuple[dict[str, dict[str, Any]], float]:
    """Image records keyed by name (position, direction, links) and the world scale (units -> mm)."""
    try:
        import scipy.io  # imported here: only AVD folders need it, and it is slow to import

        mat = scipy.io.loadmat(str(path))
    except Exception as err:  # scipy raises several types for a damaged .mat
        raise SceneLoadError(f"AVD {path}: cannot read ({type(err).__name__}: {err})") from err
    for key in ("image_structs", "scale"):
        if key not in mat:
            raise SceneLoadError(
                f"AVD {path}: missing variable {key!r} (found {sorted(k for k in mat if not k.startswith('__'))})"
            )
    structs = mat["image_structs"]
    names = structs.dtype.names or ()
    missing = [f for f in REQUIRED_FIELDS if f not in names]
    if missing:
        raise SceneLoadError(f"AVD {path}: image_structs lacks field(s) {', '.join(missing)}; has {', '.join(names)}")
    scale = float(np.asarray(mat["scale"], dtype=np.float64).ravel()[0])
    if not (math.isfinite(scale) and scale > 0):
        raise SceneLoadError(f"AVD {path}: scale must be a positive number, got {scale}")
    records: dict[str, dict[str, Any]] = {}
    for s in structs.ravel():
        name = _text(s["image_name"])
        if not name:
            raise SceneLoadError(f"AVD {path}: an image struct has an empty image_name")
        records[name] = {
            "world_pos": _vector(s["world_pos"], field="world_pos", name=name),
            "direction": _vector(s["direction"], field="direction", name=name),
            "rotate_ccw": _text(s["rotate_ccw"]),
            "links": [_text(s[f]) for f in TRANSLATE_LINKS if f in names],
        }
    if not records:
        raise SceneLoadError(f"AVD {path}: image_structs is empty")
    return records, scale


def read_cameras(path: Path) -> tuple[int, int, float, float, float, float]:
    """(width, height, fx, fy, cx, cy) from the first data line of a COLMAP cameras.txt."""
    for line in path.read_text().splitlines():
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        try:
            w, h = int(tokens[2]), int(tokens[3])
            fx, fy, cx, cy = (float(t) for t in tokens[4:8])
        except (IndexError, ValueError) as err:
            raise SceneLoadError(f"AVD {path}: expected 'ID MODEL WIDTH HEIGHT fx fy cx cy ...', got {line!r}") from err
        return w, h, fx, fy, cx, cy
    raise SceneLoadError(f"AVD {path}: no camera line found")


def group_rings(records: dict[str, dict[str, Any]], *, scene: str) -> list[list[str]]:
    """Rings of image names joined by rotate_ccw, each exactly 12 long and ordered CCW."""
    assigned: set[str] = set()
    rings = []
    for start in sorted(records):
        if start in assigned:
            continue
        ring = [start]
        cur = records[start]["rotate_ccw"]
        while cur != start:
            if cur not in records:
                raise SceneLoadError(
                    f"AVD {scene}: rotate_ccw of image {ring[-1]} names {cur!r}, which is not in image_structs"
                )
            if cur in ring or cur in assigned or len(ring) > VIEWS_PER_NODE:
                raise SceneLoadError(
                    f"AVD {scene}: the rotate_ccw chain from image {start} does not close into a ring of {VIEWS_PER_NODE} views"
                )
            ring.append(cur)
            cur = records[cur]["rotate_ccw"]
        if len(ring) != VIEWS_PER_NODE:
            raise SceneLoadError(
                f"AVD {scene}: the viewpoint ring of image {start} has {len(ring)} views, expected {VIEWS_PER_NODE}"
            )
        assigned.update(ring)
        rings.append(ring)
    return rings


def _frame(records: dict[str, dict[str, Any]], rings: list[list[str]], scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Node positions (N, 2) metres and view headings (N, 12) in a right-handed z-up frame."""
    pos = np.array([[records[n]["world_pos"] for n in ring] for ring in rings])  # (N, 12, 3)
    dirs = np.array([[records[n]["direction"] for n in ring] for ring in rings])
    xy = pos.mean(axis=1)[:, [0, 2]] * (scale / 1000.0)
    heads = np.arctan2(dirs[..., 2], dirs[..., 0])
    if np.median(wrap_angle(np.roll(heads, -1, axis=1) - heads)) < 0:  # rotate_ccw must turn CCW
        xy[:, 1] *= -1.0
        heads = np.arctan2(-dirs[..., 2], dirs[..., 0])
    return xy, heads


def _navgrid(graph: ViewGraph) -> NavGrid:
    """Floor the robot's stops stand for: discs around nodes and strips along edges."""
    lo = graph.positions.min(axis=0) - 1.0
    hi = graph.positions.max(axis=0) + 1.0
    w, h = (np.ceil((hi - lo) / NAV_CELL_M)).astype(int)
    img = np.zeros((h, w), np.uint8)
    px = np.rint((graph.positions - lo) / NAV_CELL_M - 0.5).astype(np.int32)
    radius = int(round(NAV_RADIUS_M / NAV_CELL_M))
    for a, b in graph.edges:  # build time only: a few thousand lines at most
        cv2.line(img, tuple(map(int, px[a])), tuple(map(int, px[b])), 1, thickness=2 * radius + 1)
    img[px[:, 1], px[:, 0]] = 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    img = cv2.dilate(img, kernel)
    return NavGrid(traversable=img.astype(bool), origin=(float(lo[0]), float(lo[1])), cell_size=NAV_CELL_M)


def _crop_window(native_w: int, native_h: int, camera: CameraSpec) -> tuple[int, int, int, int]:
    aspect = camera.width / camera.height
    if native_w / native_h > aspect:
        cw, ch = int(round(native_h * aspect)), native_h
    else:
        cw, ch = native_w, int(round(native_w / aspect))
    return (native_w - cw) // 2, (native_h - ch) // 2, cw, ch


def _instance_names(folder: Path) -> dict[int, str]:
    """Instance names from the dataset root's instance_id_map.txt ('name id' lines), if present."""
    path = folder.parent / "instance_id_map.txt"
    names: dict[int, str] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            parts = line.split()
            if len(parts) >= 2 and parts[-1].isdigit():
                names[int(parts[-1])] = " ".join(parts[:-1])
    return names


AVD_LAYOUT = ("image_structs.mat", "jpg_rgb", "high_res_depth", "annotations.json", "cameras.txt")


def check_avd_folder(folder: Path) -> None:
    """The cheap layout checks (``explore validate`` runs them without reading any image)."""
    if folder.exists() and not folder.is_dir():
        raise SceneLoadError(f"AVD scene {folder} is a file; expected a scene folder (e.g. .../Home_001_1)")
    if not folder.is_dir():
        raise SceneLoadError(f"AVD scene folder {folder} does not exist")
    for rel in AVD_LAYOUT:
        if not (folder / rel).exists():
            raise SceneLoadError(f"AVD scene {folder}: missing {rel} (expected the dataset's scene layout)")


FOV_TOLERANCE_DEG = 2.0


def avd_crop_hfov(folder: Path, camera: CameraSpec) -> float:
    """Horizontal field of view (degrees) of the scene's images once cropped to the camera's
    aspect ratio, from ``cameras.txt``."""
    native_w, native_h, fx, _, _, _ = read_cameras(folder / "cameras.txt")
    _, _, cw, _ = _crop_window(native_w, native_h, camera)
    return math.degrees(2 * math.atan(cw / 2.0 / fx))


def check_avd_fov(folder: Path, camera: CameraSpec) -> None:
    """The camera's HFOV must be the images' (from ``cameras.txt``): a map drawn with another
    HFOV is silently wrong. Checked at every load, not only when the cache is built."""
    crop_hfov = avd_crop_hfov(folder, camera)
    if abs(crop_hfov - camera.hfov_deg) > FOV_TOLERANCE_DEG:
        raise SceneLoadError(
            f"AVD scene {folder}: its images cropped to {camera.width}x{camera.height} span {crop_hfov:.1f} deg "
            f"(cameras.txt), but the camera's HFOV is {camera.hfov_deg} deg; set env.hfov: {crop_hfov:.1f} in the "
            "experiment file"
        )


def build_avd_cache(
    *, folder: Path, scene_id: str, path: Path, params: dict[str, Any], camera: CameraSpec, progress: bool = True
) -> Path:
    """Read an AVD scene folder and write it as a graph cache; SceneLoadError on bad input."""
    from backends.graph.build import make_progress

    folder = Path(folder)
    check_avd_folder(folder)
    records, scale = read_image_structs(folder / "image_structs.mat")
    rings = group_rings(records, scene=str(folder))
    xy, heads = _frame(records, rings, scale)
    node_of = {name: i for i, ring in enumerate(rings) for name in ring}
    for name in sorted(records):
        for field, target in zip(TRANSLATE_LINKS, records[name]["links"], strict=False):
            if target and target not in records:
                raise SceneLoadError(
                    f"AVD scene {folder}: {field} of image {name} names {target!r}, which is not in image_structs.mat"
                )
    pairs = {
        (min(node_of[n], node_of[t]), max(node_of[n], node_of[t]))
        for n in records
        for t in records[n]["links"]
        if t in node_of and node_of[t] != node_of[n]
    }
    graph = ViewGraph(xy, heads, np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2))
    graph, kept = keep_largest_component(graph=graph, scene_id=scene_id)
    rings = [rings[i] for i in kept]
    try:
        annotations = json.loads((folder / "annotations.json").read_text())
    except (OSError, ValueError) as err:
        raise SceneLoadError(f"AVD scene {folder}: annotations.json is not valid JSON ({err})") from err
    native_w, native_h, fx, _, _, _ = read_cameras(folder / "cameras.txt")
    x0, y0, cw, ch = _crop_window(native_w, native_h, camera)
    check_avd_fov(folder, camera)
    sx, sy = camera.width / cw, camera.height / ch
    names = _instance_names(folder)
    writer = None
    sightings: dict[int, list[np.ndarray]] = {}
    # Intrinsics of the cropped, resized image (square pixels), for placing objects in the world.
    cam_fx = cam_fy = fx * sx
    cam_cx, cam_cy = (camera.width - 1) / 2.0, (camera.height - 1) / 2.0
    try:
        writer = CacheWriter(
            path=path,
            scene_id=scene_id,
            params=params,
            graph=graph,
            navgrid=_navgrid(graph),
            objects=[],
            camera=camera,
            with_semantic=False,
        )
        with make_progress(enabled=progress) as bar:
            task = bar.add_task(f"AVD {folder.name}", total=graph.num_views)
            for n, ring in enumerate(rings):
                frames = [_read_view(folder, name, (x0, y0, cw, ch), camera) for name in ring]
                depth = np.stack([d for _, d in frames])
                boxes = [
                    _boxes(annotations, name, folder, (x0, y0), (sx, sy), camera, depth[k])
                    for k, name in enumerate(ring)
                ]
                writer.write_views(
                    start=graph.view_index(n, 0),
                    rgb=np.stack([r for r, _ in frames]),
                    depth_m=depth,
                    semantic=None,
                    boxes=boxes,
                )
                for k in range(len(ring)):
                    _record_sightings(
                        sightings, boxes[k], graph.view_pose(n, k), camera, (cam_fx, cam_fy, cam_cx, cam_cy)
                    )
                bar.advance(task, len(ring))
        objects = []
        for inst in sorted(sightings):
            m = np.median(np.stack(sightings[inst]), axis=0)
            objects.append(
                SceneObject(
                    instance_id=inst,
                    category=names.get(inst, f"instance-{inst}"),
                    center=(float(m[0]), float(m[1]), float(m[2])),
                    size=(float(m[3]), float(m[3]), float(m[4])),
                )
            )
        writer.set_objects(objects)
        return writer.finish()
    except BaseException:
        if writer is not None:
            writer.abort()
        raise


def _record_sightings(
    sightings: dict[int, list[np.ndarray]],
    boxes: np.ndarray,
    pose,
    camera: CameraSpec,
    intrinsics: tuple[float, float, float, float],
) -> None:
    """World estimates (x, y, z, width, height) of each boxed object from its box centre and depth."""
    fx, fy, cx, cy = intrinsics
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    for inst, x1, y1, x2, y2, dist in boxes:
        if math.isfinite(dist):
            left = -((x1 + x2) / 2.0 - cx) / fx * dist
            up = -((y1 + y2) / 2.0 - cy) / fy * dist
            sightings.setdefault(int(inst), []).append(
                np.array(
                    [
                        pose.x + c * dist - s * left,
                        pose.y + s * dist + c * left,
                        camera.height_m + up,
                        (x2 - x1) / fx * dist,
                        (y2 - y1) / fy * dist,
                    ]
                )
            )


def _check_complete_jpeg(folder: Path, path: Path) -> None:
    """A truncated JPEG decodes to a half-grey image with only a libjpeg warning that names no
    file: refuse it by its missing end-of-image marker (``FF D9``, possibly followed by padding)."""
    if path.suffix.lower() not in (".jpg", ".jpeg") or not path.is_file():
        return  # a missing file is reported by the reader below
    with open(path, "rb") as handle:
        head = handle.read(2)
        handle.seek(max(0, path.stat().st_size - 64))
        tail = handle.read()
    if head != b"\xff\xd8" or b"\xff\xd9" not in tail:
        what = "is not a JPEG (no start marker)" if head != b"\xff\xd8" else "is truncated (no JPEG end marker)"
        raise SceneLoadError(f"AVD scene {folder}: RGB image {path} {what}; re-extract it from the dataset archive")


def _read_view(
    folder: Path, name: str, window: tuple[int, int, int, int], camera: CameraSpec
) -> tuple[np.ndarray, np.ndarray]:
    x0, y0, cw, ch = window
    rgb_path = folder / "jpg_rgb" / name
    depth_path = (
        folder / "high_res_depth" / (name[:-6] + "03.png" if name.endswith("01.jpg") else Path(name).stem + ".png")
    )
    _check_complete_jpeg(folder, rgb_path)
    bgr = cv2.imread(str(rgb_path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SceneLoadError(f"AVD scene {folder}: cannot read RGB image {rgb_path}")
    raw = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise SceneLoadError(f"AVD scene {folder}: cannot read depth image {depth_path}")
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise SceneLoadError(
            f"AVD scene {folder}: depth {depth_path} must be a uint16 single-channel PNG (mm), got {raw.dtype} {raw.shape}"
        )
    if bgr.shape[:2] != raw.shape or bgr.shape[1] < x0 + cw or bgr.shape[0] < y0 + ch:
        raise SceneLoadError(
            f"AVD scene {folder}: image {name} is {bgr.shape[1]}x{bgr.shape[0]}, depth "
            f"{raw.shape[1]}x{raw.shape[0]}; both must match cameras.txt"
        )
    size = (camera.width, camera.height)
    rgb = cv2.resize(bgr[y0 : y0 + ch, x0 : x0 + cw, ::-1], size, interpolation=cv2.INTER_AREA)
    # Nearest keeps 0 (= no reading) from bleeding into valid depth.
    depth = (
        cv2.resize(raw[y0 : y0 + ch, x0 : x0 + cw], size, interpolation=cv2.INTER_NEAREST).astype(np.float32) / 1000.0
    )
    depth[(depth < camera.min_depth) | (depth > camera.max_depth)] = 0.0
    return np.ascontiguousarray(rgb), depth


def _boxes(
    annotations: dict,
    name: str,
    folder: Path,
    origin: tuple[int, int],
    scale: tuple[float, float],
    camera: CameraSpec,
    depth: np.ndarray,
) -> np.ndarray:
    entry = annotations.get(name)
    if not isinstance(entry, dict) or "bounding_boxes" not in entry:
        raise SceneLoadError(f"AVD scene {folder}: annotations.json has no bounding_boxes for image {name}")
    raw = np.asarray(entry["bounding_boxes"], dtype=np.float64)
    if raw.size == 0:
        return np.zeros((0, 6))
    if raw.ndim != 2 or raw.shape[1] < 5:
        raise SceneLoadError(
            f"AVD scene {folder}: bounding_boxes of {name} must be rows [x1, y1, x2, y2, id, difficulty]"
        )
    x1 = np.clip((raw[:, 0] - origin[0]) * scale[0], 0, camera.width)
    x2 = np.clip((raw[:, 2] + 1 - origin[0]) * scale[0], 0, camera.width)  # AVD corners are inclusive
    y1 = np.clip((raw[:, 1] - origin[1]) * scale[1], 0, camera.height)
    y2 = np.clip((raw[:, 3] + 1 - origin[1]) * scale[1], 0, camera.height)
    rows = np.stack(
        [raw[:, 4], np.floor(x1), np.floor(y1), np.ceil(x2), np.ceil(y2), np.full(raw.shape[0], np.inf)], axis=1
    )
    rows = rows[(rows[:, 3] > rows[:, 1]) & (rows[:, 4] > rows[:, 2])]
    for row in rows:  # per box (a handful per view), not per pixel
        patch = depth[int(row[2]) : int(row[4]), int(row[1]) : int(row[3])]
        valid = patch[patch > 0]
        if valid.size:
            row[5] = float(np.median(valid))
    return rows
