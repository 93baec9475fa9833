"""explore_plugins/noise."""
