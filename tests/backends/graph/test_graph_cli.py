"""`explore scenes build` dispatches to backends.graph.cache.cli_build."""

from backends.graph.avd_synthetic import write_synthetic_avd_scene
from backends.graph.cache import SceneCache
from core.cli import main


def test_build_avd_scene_from_cli(tmp_path, capsys):
    folder = write_synthetic_avd_scene(folder=tmp_path / "Home_002_1", nodes_xz=[(0, 0), (0.3, 0), (0.6, 0)])
    argv = [
        "scenes",
        "build",
        f"avd:{folder}",
        "--width",
        "32",
        "--height",
        "18",
        "--cache-dir",
        str(tmp_path / "c"),
        "--no-progress",
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    path = out.strip().split(": ")[-1]
    cache = SceneCache(path=path)
    assert cache.graph.num_nodes == 3 and cache.camera.width == 32
    cache.close()
    assert main(argv) == 0  # valid cache: nothing rebuilt, same path printed
    assert capsys.readouterr().out == out


def test_cli_reports_bad_scene(tmp_path, capsys):
    code = main(["scenes", "build", f"avd:{tmp_path / 'nope'}", "--cache-dir", str(tmp_path), "--no-progress"])
    assert code == 1
    assert "does not exist" in capsys.readouterr().err
