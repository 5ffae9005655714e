"""Registered tasks, one folder per task family: ``tracking/`` (keypoint tracking) and
``contact/`` (contact-conditioned tracking). A family folder holds one small module per
task (or motion) that registers it, its commands and terms in ``mdp/`` and its env recipe
per robot in ``config/<robot>/`` (e.g. ``config/g1/``). The registry imports the task modules
of every family (``registry.task_modules``); ``mdp/`` and ``config/`` are imported when a
task is built. Robot-generic terms live in ``contactmimic.mdp``."""
