"""Packages outside the checkout extend the library through entry-point groups.

Each entry of a group names a module or a callable; loading imports the module, and calls
the callable, which registers what the package adds (``register_task``,
``register_object``). This module imports nothing heavy: ``cm-train --list`` loads the task
group before torch.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from contactmimic.errors import ContactMimicError


class PluginError(ContactMimicError):
    """An installed package's entry point that fails to import or to register."""


def load_entry_points(group: str) -> list[str]:
    """Import every entry point of ``group`` and call those that name a callable; the
    names loaded, in order. A failing one is one error line naming its distribution and
    entry point."""
    loaded: list[str] = []
    for ep in entry_points(group=group):
        try:
            target = ep.load()
            if callable(target):
                target()
        except Exception as exc:
            dist = ep.dist.name if ep.dist is not None else None
            where = f" of package {dist}" if dist else ""
            fix = f"fix or uninstall {dist}" if dist else "fix or uninstall its package"
            raise PluginError(
                f"entry point '{ep.name} = {ep.value}' ({group}){where} fails to load "
                f"({type(exc).__name__}: {_one_line(exc)}); {fix}") from exc
        loaded.append(ep.name)
    return loaded


def _one_line(exc: BaseException) -> str:
    return " ".join(ln.strip() for ln in str(exc).splitlines() if ln.strip()) or "no message"
