"""Registered tasks, one folder per task family: ``tracking/`` (keypoint tracking) and
``contact/`` (contact-conditioned tracking), each with its env recipe per robot
(``config/<robot>/``, e.g. ``config/g1/``), its task-specific commands and one small module
per motion. The registry imports every module
of every family (generic terms live in ``contactmimic.mdp``)."""
