"""The ContactMimic recipe of the Unitree G1: one motion (``env_cfg.py``) and a set of
motions in one policy (``multi_env_cfg.py``)."""
