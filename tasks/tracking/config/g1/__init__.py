"""The keypoint-tracking recipe of the Unitree G1 (``env_cfg.py``)."""
