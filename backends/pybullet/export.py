"""Export a procedural house as a mesh scan (.glb / .obj / .ply) with its object sidecar.

Lets a procedural scene be used by any mesh-based simulator, and gives the mesh loader a ground
truth to be tested against (the round trip house -> .glb -> ``mesh:`` scene must keep the
navigable area). glTF is y-up by specification, so ``.glb``/``.gltf`` files are written y-up;
``.obj``/``.ply`` stay z-up like the rest of ExploreBench.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh

from backends.pybullet.furniture import Part
from backends.pybullet.layout import WALL_T, HouseLayout

# z-up (ExploreBench) -> y-up (glTF): rotate -90 deg about x, so +z becomes +y
Z_UP_TO_Y_UP = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])


def _part_mesh(part: Part) -> trimesh.Trimesh:
    if part.shape == "box":
        mesh = trimesh.creation.box(extents=[2 * h for h in part.half])
    else:
        mesh = trimesh.creation.cylinder(radius=part.half[0], height=2 * part.half[2], sections=16)
    mesh.apply_translation(part.center)
    rgba = (np.array(part.rgba) * 255).astype(np.uint8)
    mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=np.tile(rgba, (len(mesh.faces), 1)))
    return mesh


def layout_to_scene(layout: HouseLayout, *, ceiling: bool = True) -> trimesh.Scene:
    """A z-up trimesh Scene of the house: wall pieces, floor and ceiling slabs, object parts."""
    scene = trimesh.Scene()
    wall_color = (0.9, 0.88, 0.85, 1.0)
    for i, w in enumerate(layout.walls):
        scene.add_geometry(_part_mesh(Part(w.shape, w.center, w.half, wall_color)), geom_name=f"wall_{i}")
    pad = WALL_T / 2
    h = layout.ceiling_height
    for room in layout.rooms:
        for j, (x0, y0, x1, y1) in enumerate(room.rects):
            half_xy = ((x1 - x0) / 2 + pad, (y1 - y0) / 2 + pad)
            mid = ((x0 + x1) / 2, (y0 + y1) / 2)
            floor = Part("box", (*mid, -0.025), (*half_xy, 0.025), (0.6, 0.45, 0.3, 1.0))
            scene.add_geometry(_part_mesh(floor), geom_name=f"floor_{room.index}_{j}")
            if ceiling:
                top = Part("box", (*mid, h + 0.025), (*half_xy, 0.025), (0.97, 0.97, 0.97, 1.0))
                scene.add_geometry(_part_mesh(top), geom_name=f"ceiling_{room.index}_{j}")
    for obj in layout.objects:
        meshes = [_part_mesh(p) for p in obj.parts]
        scene.add_geometry(trimesh.util.concatenate(meshes), geom_name=f"object_{obj.instance_id}_{obj.category}")
    return scene


def export_layout(layout: HouseLayout, *, path: str | Path, ceiling: bool = True) -> Path:
    """Write the house to ``path`` (format from its suffix) and ``<stem>.objects.json`` beside it.

    Sidecar annotations are in the file's own frame (y-up for glTF), like a scan's would be.
    """
    path = Path(path)
    scene = layout_to_scene(layout, ceiling=ceiling)
    gltf = path.suffix.lower() in (".glb", ".gltf")
    if gltf:
        scene.apply_transform(Z_UP_TO_Y_UP)
    if path.suffix.lower() in (".obj", ".ply"):
        scene.to_mesh().export(path)
    else:
        scene.export(path)
    records = []
    for obj in layout.objects:
        lo, hi = obj.bounds()
        center, size = (lo + hi) / 2, hi - lo
        if gltf:
            center = Z_UP_TO_Y_UP[:3, :3] @ center
            size = np.abs(Z_UP_TO_Y_UP[:3, :3]) @ size
        records.append(
            {
                "instance_id": obj.instance_id,
                "category": obj.category,
                "center": [float(v) for v in center],
                "size": [float(v) for v in size],
            }
        )
    sidecar = path.with_suffix(".objects.json")
    sidecar.write_text(json.dumps(records, indent=1))
    return path
