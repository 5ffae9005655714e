"""Robot models and constants (installed from the repository folder robots/)."""
