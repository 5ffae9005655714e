"""The keypoint-tracking family's command and terms: the motion command
(``motion_command.py``) and the observations, rewards and terminations that read it."""
