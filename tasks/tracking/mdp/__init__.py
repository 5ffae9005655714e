"""The keypoint-tracking family's command and terms: the motion command
(``motion_command.py``) and the observations, rewards and terminations that read it."""

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the command provides the library's protocol (the type check says so)
    from contactmimic.managers.command_protocols import ReferenceCommand
    from contactmimic.tasks.tracking.mdp.motion_command import MotionCommand

    _reference: type[ReferenceCommand] = MotionCommand
