"""contactmimic.cli."""
