"""contactmimic.rl."""
