"""Shared command-line plumbing: one-line errors, run folders, env construction."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from contactmimic.errors import ContactMimicError
from contactmimic.utils.runtime import cpu_torch_threads as cpu_torch_threads
from contactmimic.utils.runtime import default_warp_cache as default_warp_cache
from contactmimic.utils.runtime import init_warp as init_warp
from contactmimic.utils.runtime import quiet_stdout as quiet_stdout


def run_cli(main: Callable[[], int | None]) -> int:
    """Run ``main``; user errors become one ``error:`` line on stderr and exit code 2."""
    try:
        return int(main() or 0)
    except ContactMimicError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def checkout_commit() -> str:
    """The short commit of this code: its git checkout's, outside one ``CONTACTMIMIC_COMMIT``
    (set where the tree was copied without its history), else ``unknown``
    (``utils/code_version.py``; cm-train also knows it from an earlier piece of the run that
    ran the same sources)."""
    from contactmimic.utils.code_version import code_commit

    return code_commit()[0]


def to_jsonable(obj: object) -> Any:  # Any: JSON data
    """Dataclass configs (with functions and classes inside) as JSON-friendly data."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if callable(obj):
        return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}"
    if isinstance(obj, str | int | float | bool) or obj is None:
        return obj
    return repr(obj)


def write_json(path: Path, data: object) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=False))


def check_device(device: str | None) -> None:
    """``--device`` checked before torch is imported: ``cpu``, ``cuda`` or ``cuda:N``, and
    for cuda a driver that sees a GPU (the CUDA driver library, asked directly; the same
    error line as the simulator's, seconds sooner)."""
    from contactmimic.errors import DeviceError

    if device is None or device == "cpu":
        return
    kind, _, index = device.partition(":")
    if kind != "cuda" or (index and not index.isdigit()):
        raise DeviceError(f"unknown device '{device}'; use 'cpu', 'cuda' or 'cuda:N'")
    if _cuda_device_count() == 0:
        raise DeviceError(
            f"device '{device}' requested but no CUDA GPU is visible to torch; pass --device "
            "cpu (or check the NVIDIA driver / CUDA_VISIBLE_DEVICES)")


def _cuda_device_count() -> int:
    """GPUs the CUDA driver reports (0 without a driver); -1 when it cannot be asked."""
    import ctypes

    if os.environ.get("CUDA_VISIBLE_DEVICES", None) in ("", "-1"):
        return 0
    try:
        cuda = ctypes.CDLL("libcuda.so.1")
    except OSError:
        return 0 if sys.platform.startswith("linux") else -1
    count = ctypes.c_int(0)
    if cuda.cuInit(0) != 0 or cuda.cuDeviceGetCount(ctypes.byref(count)) != 0:
        return 0
    return count.value
