"""While warp compiles kernels (a first run: a minute or more on a CPU), the commands say so,
where they are cached, and when it is done; a cached run says nothing. And a run whose ETA
exceeds a day is pointed out."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from contactmimic.rl.progress import long_run_warning
from contactmimic.utils import kernel_notice

_TINY = '''
import warp as wp
from contactmimic.cli.common import init_warp
from contactmimic.utils.kernel_notice import kernels_ready

@wp.kernel
def twice(a: wp.array(dtype=float)):
    a[wp.tid()] = 2.0 * a[wp.tid()]

init_warp("cpu")
wp.launch(twice, dim=4, inputs=[wp.zeros(4, dtype=float, device="cpu")], device="cpu")
kernels_ready()
print("END")
'''


def _run(cache: Path, script: Path) -> str:
    env = {**os.environ, "WARP_CACHE_PATH": str(cache)}
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def test_a_compile_is_announced_with_its_cache_and_its_end(tmp_path: Path) -> None:
    script = tmp_path / "tiny_kernel.py"
    script.write_text(_TINY)
    first = _run(tmp_path / "cache", script).splitlines()
    assert first[0].startswith("compiling the simulator's kernels for cpu (once: cached in "
                               f"{tmp_path / 'cache'}"), first
    assert first[1].startswith("kernels compiled: 1 module in ") and first[2] == "END", first
    assert _run(tmp_path / "cache", script).splitlines() == ["END"]  # cached: silence


def test_the_hook_fits_this_warp() -> None:
    cls = kernel_notice._warp_module_class()
    assert cls is not None and kernel_notice.install("cpu", cls)


def test_a_run_longer_than_a_day_is_pointed_out() -> None:
    assert long_run_warning(3600.0, 300) is None
    warning = long_run_warning(3 * 86400.0 + 5, 30000)
    assert warning is not None and warning.startswith("warning: at this pace the 30000 "
                                                      "iterations end in 3 days")
    assert "--max-iterations" in warning


@pytest.fixture(autouse=True)
def _fresh_notice() -> None:
    kernel_notice.NOTICE.started, kernel_notice.NOTICE.modules = None, 0
