"""The keypoint-tracking recipe per robot: one folder per robot (``g1/``), each with the env
config its tasks build (``env_cfg.py``). The registry does not import it when it lists the
tasks (the family's ``HELPERS``)."""
