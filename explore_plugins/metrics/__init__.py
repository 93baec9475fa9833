"""explore_plugins/metrics."""
