"""The ContactMimic recipe of the Unitree G1: one motion (``env_cfg.py``), any labelled clip
(``clip_env_cfg.py``, Contact-Clip), a set of motions in one policy (``multi_env_cfg.py``)
and the key joint cm-eval reports per target (``key_joints.py``)."""
