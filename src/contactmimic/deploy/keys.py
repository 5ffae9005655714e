"""The operator's keys while ``cm-deploy`` runs (a terminal only): space or ``q`` stops
(damping), ``o`` / ``n`` / ``c`` command the label off / on / the clip's."""

from __future__ import annotations

import sys
import threading
from typing import Any

from contactmimic.deploy.controller import Operator

KEYS = {" ": "stop", "q": "stop", "o": "off", "n": "on", "c": "clip"}
HELP = "keys: space or q stop (damping), o label off, n label on, c the clip's label"


class KeyReader:
    """Reads single keys from the terminal in a thread and sets ``operator``'s fields;
    restores the terminal on ``close``. Without a terminal it reads nothing."""

    def __init__(self, operator: Operator) -> None:
        self.operator = operator
        self._saved: list[Any] | None = None  # termios attributes
        self.active = sys.stdin.isatty()
        if not self.active:
            return
        import termios
        import tty

        fd = sys.stdin.fileno()
        self._saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        while True:
            ch = sys.stdin.read(1)
            what = KEYS.get(ch.lower()) if ch else "stop"
            if what == "stop":
                self.operator.stop = True
                return
            if what is not None:
                self.operator.label_mode = what

    def close(self) -> None:
        if self._saved is not None:
            import termios

            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._saved)
            self._saved = None
