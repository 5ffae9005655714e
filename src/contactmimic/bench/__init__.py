"""Benchmark helpers shared by the scripts in ``tools/`` (timing, device names)."""
