"""Progress bars for long work (tqdm): count, elapsed and remaining time on stderr, only
when stderr is a terminal and the user did not ask for ``--quiet``."""

from __future__ import annotations

import os
import sys
from typing import Any

FALLBACK_COLUMNS = 80
"""The bar's width where the terminal reports none (``script`` without a terminal,
``docker exec -t``: zero columns, which made tqdm print blank lines)."""
FALLBACK_ROWS = 24
"""Its height there (tqdm hides every bar below a screen of zero rows)."""


def bar_columns() -> int | None:
    """None where the terminal reports its width (the bar follows resizes), else
    ``FALLBACK_COLUMNS``."""
    try:
        columns = os.get_terminal_size(sys.stderr.fileno()).columns
    except (OSError, ValueError, AttributeError):
        columns = 0
    return None if columns > 0 else FALLBACK_COLUMNS


def progress_bar(total: int, desc: str, unit: str = "step", quiet: bool = False) -> Any:
    """A ``tqdm`` bar of ``total`` units; a silent one when ``quiet`` or when stderr is not
    a terminal (a log file or a pipe gets no bar lines)."""
    from tqdm import tqdm

    enabled = not quiet and sys.stderr.isatty()
    fixed = bar_columns() if enabled else None
    return tqdm(total=total, desc=desc, unit=unit, disable=not enabled, leave=True,
                dynamic_ncols=fixed is None, ncols=fixed, nrows=FALLBACK_ROWS if fixed else None,
                file=sys.stderr)
