"""explore_plugins/baselines."""
