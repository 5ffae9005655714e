"""Small wording helpers of the messages and tables."""

from __future__ import annotations


def plural(count: int, noun: str, many: str | None = None) -> str:
    """``1 episode``, ``2 episodes`` (``many``: an irregular plural)."""
    return f"{count} {noun if count == 1 else (many or noun + 's')}"
