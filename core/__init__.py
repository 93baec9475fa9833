"""ExploreBench core: interfaces, plugin manager, environment, spatial memory, config, runner."""

from core.hookspecs import hookimpl

__version__ = "0.1.0"

__all__ = ["hookimpl", "__version__"]
