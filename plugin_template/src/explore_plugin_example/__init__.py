"""explore-plugin-example: a template third-party plugin for ExploreBench."""

__version__ = "0.1.0"
