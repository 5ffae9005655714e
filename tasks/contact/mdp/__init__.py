"""The contact family's commands and terms: the contact command (``contact_command.py``),
the command over a set of motions (``multi_motion_*.py``), what the two share
(``contact_command_base.py`` and the parts it names), Contact-Clip's command
(``clip_command.py``) and the contact-aware terms."""

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the commands provide the library's protocols (the type check says so)
    from contactmimic.managers.command_protocols import ContactReference, MotionSetCommand
    from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommand
    from contactmimic.tasks.contact.mdp.multi_motion_command import MultiMotionCommand

    _contact: type[ContactReference] = ContactMotionCommand
    _set: type[ContactReference] = MultiMotionCommand
    _choice: type[MotionSetCommand] = MultiMotionCommand
