"""Registered tasks: one small module per task, discovered by name."""
