"""The keypoint-tracking family (BeyondMimic's recipe per robot, ``config/<robot>/``) and
its task, Track-Stand-Squat."""

HELPERS = ("config",)
"""Modules and packages that build env configs and register no task: the registry leaves
them to be imported when a task is built (listing the tasks needs no simulator)."""
