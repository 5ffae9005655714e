"""Registered tasks, one folder per task family: ``tracking/`` (keypoint tracking) and
``contact/`` (contact-conditioned tracking). A family folder holds one small module per
task (or motion) that registers it, its env recipes (named in the family's ``HELPERS``),
and its commands and terms in ``mdp/``. The registry imports the task modules of every
family (``registry.task_modules``); recipes and ``mdp/`` are imported when a task is built.
Robot-generic terms live in ``contactmimic.mdp``."""
