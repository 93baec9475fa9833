"""explore_plugins."""
