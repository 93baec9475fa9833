"""The version is single-sourced from the installed package metadata (pyproject.toml)."""

import importlib.metadata
import subprocess
import sys

import core


def test_version_comes_from_the_package_metadata():
    assert core.__version__ == importlib.metadata.version("explore-bench")
    out = subprocess.run([sys.executable, "-m", "core", "--version"], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == f"explore {core.__version__} (explore-bench)"
