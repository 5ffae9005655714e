"""contactmimic.mdp."""
