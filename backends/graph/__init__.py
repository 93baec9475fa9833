"""backends/graph."""
