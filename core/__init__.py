"""ExploreBench core: interfaces, plugin manager, environment, spatial memory, config, runner."""

import importlib.metadata

from core.hookspecs import hookimpl

try:  # single source: the version in pyproject.toml, as installed
    __version__ = importlib.metadata.version("explore-bench")
except importlib.metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

__all__ = ["hookimpl", "__version__"]
