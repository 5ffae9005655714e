"""contactmimic.utils."""
