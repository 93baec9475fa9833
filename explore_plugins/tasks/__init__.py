"""explore_plugins/tasks."""
