"""contactmimic.motion."""
