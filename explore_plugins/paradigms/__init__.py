"""explore_plugins/paradigms."""
