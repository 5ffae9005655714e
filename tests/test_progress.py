"""The progress logger prints one line per iteration, steps/s counting every rank; an
rsl-rl without what the runner's hooks rely on is one error line."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys

import pytest
import torch

from contactmimic.rl.rsl_rl_hooks import HookedLogger
from contactmimic.utils.kernel_notice import kernels_ready


class _Writer:
    def add_scalar(self, *args: object, **kwargs: object) -> None:
        pass


def _logger(world_size: int, verbose: bool = False) -> HookedLogger:
    cfg = {"num_steps_per_env": 24, "algorithm": {}}
    logger = HookedLogger(log_dir=None, cfg=cfg, env_cfg={}, num_envs=8,
                            is_distributed=world_size > 1, gpu_world_size=world_size,
                            gpu_global_rank=0, device="cpu")
    logger.writer = _Writer()  # type: ignore[assignment]  # what rank 0 has once learning
    logger.verbose = verbose
    logger.rewbuffer.extend([1.0, 2.0])
    logger.lenbuffer.extend([10.0, 30.0])
    return logger


def _log(logger: HookedLogger, it: int) -> None:
    logger.log(it=it, start_it=0, total_it=4, collect_time=0.3, learn_time=0.1,
               loss_dict={"surrogate": 0.5}, learning_rate=1e-3,
               action_std=torch.ones(3), rnd_weight=None)


@pytest.mark.parametrize("world_size", [1, 3])
def test_one_line_per_iteration(world_size: int, capsys: pytest.CaptureFixture[str]) -> None:
    logger = _logger(world_size)
    kernels_ready()  # kernels an earlier test compiled: their notice is not this test's
    capsys.readouterr()
    _log(logger, 0)
    _log(logger, 1)
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and all(ln.startswith("it ") for ln in lines)
    m = re.fullmatch(r"it +2/4 \| +(\d+) steps/s \| mean reward +1\.500 \| "
                     r"episode length +20\.0 \| iter +0\.40s \| ETA 0:00:00", lines[1])
    assert m, lines[1]
    assert int(m[1]) == 24 * 8 * world_size / 0.4  # all ranks' worlds
    assert logger.tot_timesteps == 2 * 24 * 8 * world_size  # rsl-rl's bookkeeping still runs


def test_verbose_prints_rsl_rl_block(capsys: pytest.CaptureFixture[str]) -> None:
    _log(_logger(1, verbose=True), 0)
    out = capsys.readouterr().out
    assert "Learning iteration 0/4" in out and not out.startswith("it ")


def test_no_writer_prints_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    logger = _logger(1)
    logger.writer = None  # another rank of a distributed run
    _log(logger, 0)
    assert capsys.readouterr().out == ""


def test_progress_bars_only_on_a_terminal_and_not_when_quiet(monkeypatch) -> None:
    import io
    import sys

    from contactmimic.utils.progress import progress_bar

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stderr", io.StringIO())  # a pipe or a log file
    assert progress_bar(10, "x").disable
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    bar = progress_bar(10, "eval near_on", unit="step")
    assert not bar.disable
    bar.update(4)
    bar.close()
    shown = term.getvalue()
    assert "eval near_on" in shown and "4/10" in shown and "<" in shown  # elapsed<remaining
    assert progress_bar(10, "x", quiet=True).disable


def test_a_run_longer_than_a_day_is_pointed_out_once(capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    logger = _logger(1)
    for it in range(5):
        logger.log(it=it, start_it=0, total_it=30000, collect_time=10.0, learn_time=0.1,
                   loss_dict={"surrogate": 0.5}, learning_rate=1e-3,
                   action_std=torch.ones(3), rnd_weight=None)
    warnings = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("warning")]
    assert len(warnings) == 1 and "--max-iterations" in warnings[0], warnings
    assert "30000 iterations end in 3 days" in warnings[0]


@pytest.mark.skipif(shutil.which("script") is None, reason="needs util-linux script")
def test_a_terminal_of_zero_columns_gets_a_fixed_width_bar() -> None:
    """``script`` started without a terminal gives the command a tty of 0 x 0: the bar is
    drawn at a fixed width (it printed blank lines)."""
    code = ("from contactmimic.utils.progress import progress_bar\n"
            "with progress_bar(3, 'deploy check') as bar:\n"
            "    for _ in range(3):\n        bar.update(1)\n")
    command = shlex.join([sys.executable, "-c", code])
    proc = subprocess.run(["script", "-qc", command, "/dev/null"], capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    frames = [f.strip() for f in proc.stdout.replace("\n", "\r").split("\r") if f.strip()]
    assert frames and all(f.startswith("deploy check:") for f in frames), proc.stdout
    assert "3/3" in frames[-1]


def test_an_rsl_rl_without_a_hooked_method_is_one_error_line(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from rsl_rl.utils.logger import Logger

    from contactmimic.rl.rsl_rl_hooks import TESTED_WITH, RslRlVersionError, check_rsl_rl

    check_rsl_rl()  # the installed one has everything
    monkeypatch.delattr(Logger, "process_env_step")
    with pytest.raises(RslRlVersionError) as err:
        check_rsl_rl()
    message = str(err.value)
    assert "no Logger.process_env_step" in message and "stop check" in message
    assert f"rsl-rl-lib=={TESTED_WITH}" in message and "\n" not in message
