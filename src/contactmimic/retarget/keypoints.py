"""The name of the human marker set's root keypoint, shared by the keypoint sources (the
authored sketches, the HUMOTO reader) and the IK; it imports nothing."""

from __future__ import annotations

ROOT_KEYPOINT = "pelvis"
"""The human marker set's root keypoint (the mocap root: HUMOTO's ``Hips``), which the
robot's root body follows. A keypoint name, whatever the robot calls its root body."""
