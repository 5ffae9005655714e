"""contactmimic.envs."""
