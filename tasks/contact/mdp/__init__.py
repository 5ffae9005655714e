"""The contact family's commands and terms: the contact command (``contact_command.py``),
the command over a set of motions (``multi_motion_*.py``) and the contact-aware terms."""
