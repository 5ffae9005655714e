"""Say when warp compiles kernels, and when it is done: the first run of a task on a machine
(or after an update) compiles the simulator's kernels, ~a minute or more on a CPU, with no
output of its own. Later runs load them from the kernel cache at once and print nothing."""

from __future__ import annotations

import importlib
import os
import sys
import time
from typing import Any

_HOOK = "_contactmimic_notice"


class _Notice:
    def __init__(self) -> None:
        self.device = ""
        self.started: float | None = None
        self.modules = 0

    def before(self, output_dir: Any, output_name: Any) -> None:  # Any: warp's
        """Called before a module is built: announce the first compile of a burst."""
        if output_dir is None or output_name is None:
            return
        if os.path.exists(os.path.join(os.fspath(output_dir), os.fspath(output_name))):
            return  # cached: nothing to say
        if self.started is None:
            self.started = time.monotonic()
            print(f"compiling the simulator's kernels for {self.device or 'this device'} "
                  f"(once: cached in {os.fspath(output_dir).rsplit(os.sep, 1)[0]}; a minute "
                  "or more on a CPU) ...", flush=True)

    def done(self) -> None:
        """After the first step or iteration: say how long the compiling took, once."""
        if self.started is None or not self.modules:
            return
        print(f"kernels compiled: {self.modules} module{'' if self.modules == 1 else 's'} in "
              f"{time.monotonic() - self.started:.0f} s (later runs load them from the "
              "cache)", flush=True)
        self.started, self.modules = None, 0


NOTICE = _Notice()


def _warp_module_class() -> Any:
    for name in ("warp._src.context", "warp.context"):
        try:
            cls = getattr(importlib.import_module(name), "Module", None)
        except ImportError:
            continue
        if cls is not None and hasattr(cls, "_compile"):
            return cls
    return None


def install(device: str, module_cls: Any = None) -> bool:  # Any: warp's Module
    """Wrap warp's module build so its first compile is announced (``NOTICE.done`` says
    when it finished). False where this warp has no such method: then nothing is said."""
    cls = module_cls if module_cls is not None else _warp_module_class()
    NOTICE.device = device
    if cls is None:
        return False
    original = cls._compile
    if getattr(original, _HOOK, False):
        return True

    def _compile(self: Any, device: Any = None, output_dir: Any = None,  # Any: warp's
                 output_name: Any = None, *args: Any, **kwargs: Any) -> Any:  # Any: warp's
        try:
            NOTICE.before(output_dir, output_name)
        except Exception as exc:  # the notice never stops a build
            print(f"(kernel notice: {exc})", file=sys.stderr)
        compiled = original(self, device, output_dir, output_name, *args, **kwargs)
        if compiled:
            NOTICE.modules += 1
        return compiled

    setattr(_compile, _HOOK, True)
    cls._compile = _compile
    return True


def kernels_ready() -> None:
    """Say that the kernels compiled since the notice are ready (once per burst)."""
    NOTICE.done()
