"""Throw-away plugin distributions for tests: a module plus a ``*.dist-info`` folder (METADATA and
``entry_points.txt`` in the ``explore`` group) written into a folder that is then put on
``sys.path`` (or ``PYTHONPATH`` of a subprocess). ``importlib.metadata`` finds such a folder like
an installed distribution, so the registry loads the plugin exactly as it would a pip-installed
one. The ``make_distribution`` pytest fixture (``core.testing.pytest_plugin``) wraps this for
in-process tests; third-party suites get it too.
"""

from __future__ import annotations

import textwrap
from pathlib import Path


def write_distribution(
    folder: Path, *, dist: str, module: str, source: str, version: str = "0.1", entry_point: str | None = None
) -> Path:
    """Write ``module.py`` (``source``, dedented) and ``<dist>-<version>.dist-info`` declaring it
    as the ``explore`` entry point ``entry_point`` (default: the distribution name) into
    ``folder``; return the module file."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{module}.py"
    path.write_text(textwrap.dedent(source))
    info = folder / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(f"[explore]\n{entry_point or dist} = {module}\n")
    return path
