"""explore_plugins/learning."""
