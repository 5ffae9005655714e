"""The contact-conditioned family (the ContactMimic recipe per robot, ``config/<robot>/``):
one module per motion registering its three ids, and Contact-Clip (any labelled clip, its
command in ``mdp/clip_command.py``)."""

HELPERS = ("config", "motion_settings", "settings")
"""Modules and packages that build env configs and register no task: the registry leaves
them to be imported when a task is built (listing the tasks needs no simulator)."""
