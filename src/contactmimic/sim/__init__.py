"""contactmimic.sim."""
