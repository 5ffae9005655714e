"""The keypoint-tracking family (BeyondMimic's recipe, ``recipe.py``) and its task,
Track-Stand-Squat."""

HELPERS = ("recipe",)
"""Modules that build env configs and register no task: the registry leaves them to be
imported when a task is built (listing the tasks needs no simulator)."""
