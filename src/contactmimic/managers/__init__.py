"""contactmimic.managers."""
