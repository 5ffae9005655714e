"""Progress bars for long work (tqdm): count, elapsed and remaining time on stderr, only
when stderr is a terminal and the user did not ask for ``--quiet``."""

from __future__ import annotations

import sys
from typing import Any


def progress_bar(total: int, desc: str, unit: str = "step", quiet: bool = False) -> Any:
    """A ``tqdm`` bar of ``total`` units; a silent one when ``quiet`` or when stderr is not
    a terminal (a log file or a pipe gets no bar lines)."""
    from tqdm import tqdm

    enabled = not quiet and sys.stderr.isatty()
    return tqdm(total=total, desc=desc, unit=unit, disable=not enabled, leave=True,
                dynamic_ncols=True, file=sys.stderr)
