"""AVD folders that are damaged say so, naming the file: a truncated JPEG, a move link to an
image that does not exist, a folder given as a file, a field of view that differs from the
camera's (checked by `explore validate` too, through check_scene)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from backends.graph.avd_synthetic import image_name, write_synthetic_avd_scene
from backends.graph.backend import GraphBackend
from core.errors import SceneLoadError
from core.types import CameraSpec

CAM = CameraSpec(width=32, height=18, hfov_deg=90.0)
GRID = [(x * 0.3, 0.0) for x in range(2)]


def backend(tmp_path, camera=CAM):
    return GraphBackend(camera=camera, cache_dir=str(tmp_path / "cache"), source_backend="", progress=False)


def load_error(tmp_path, folder, camera=CAM) -> str:
    b = backend(tmp_path, camera)
    with pytest.raises(SceneLoadError) as info:
        b.load(scene_id=f"avd:{folder}")
    b.close()
    return str(info.value)


def test_truncated_jpeg_is_an_error_naming_the_file(tmp_path):
    folder = write_synthetic_avd_scene(folder=tmp_path / "Home_001_1", nodes_xz=GRID)
    image = folder / "jpg_rgb" / image_name(1, 4)
    data = image.read_bytes()
    image.write_bytes(data[: len(data) // 2])
    assert load_error(tmp_path, folder) == (
        f"AVD scene {folder}: RGB image {image} is truncated (no JPEG end marker); re-extract it from the "
        "dataset archive"
    )


def test_move_link_to_a_missing_image_is_an_error(tmp_path):
    folder = write_synthetic_avd_scene(folder=tmp_path / "Home_001_1", nodes_xz=GRID)
    mat = scipy.io.loadmat(str(folder / "image_structs.mat"))
    structs = mat["image_structs"]
    structs[0, 0]["translate_forward"] = np.array(["000110099990101.jpg"])
    scipy.io.savemat(str(folder / "image_structs.mat"), {"image_structs": structs, "scale": mat["scale"]})
    message = load_error(tmp_path, folder)
    assert "translate_forward of image" in message
    assert "names '000110099990101.jpg', which is not in image_structs.mat" in message


def test_scene_that_is_a_file(tmp_path):
    path = tmp_path / "Home_001_1"
    path.write_text("not a folder")
    b = backend(tmp_path)
    with pytest.raises(SceneLoadError, match="is a file; expected a scene folder"):
        b.check_scene(scene_id=f"avd:{path}")


def test_check_scene_reads_the_field_of_view_from_cameras_txt(tmp_path):
    folder = write_synthetic_avd_scene(folder=tmp_path / "Home_001_1", nodes_xz=GRID, hfov_deg=70.0)
    with pytest.raises(SceneLoadError, match=r"set env.hfov: 70.0 in the experiment file"):
        backend(tmp_path).check_scene(scene_id=f"avd:{folder}")
    backend(tmp_path, CameraSpec(width=32, height=18, hfov_deg=70.0)).check_scene(scene_id=f"avd:{folder}")
