"""The progress logger prints one line per iteration, steps/s counting every rank."""

from __future__ import annotations

import re

import pytest
import torch

from contactmimic.rl.progress import ProgressLogger


class _Writer:
    def add_scalar(self, *args: object, **kwargs: object) -> None:
        pass


def _logger(world_size: int, verbose: bool = False) -> ProgressLogger:
    cfg = {"num_steps_per_env": 24, "algorithm": {}}
    logger = ProgressLogger(log_dir=None, cfg=cfg, env_cfg={}, num_envs=8,
                            is_distributed=world_size > 1, gpu_world_size=world_size,
                            gpu_global_rank=0, device="cpu")
    logger.writer = _Writer()  # type: ignore[assignment]  # what rank 0 has once learning
    logger.verbose = verbose
    logger.rewbuffer.extend([1.0, 2.0])
    logger.lenbuffer.extend([10.0, 30.0])
    return logger


def _log(logger: ProgressLogger, it: int) -> None:
    logger.log(it=it, start_it=0, total_it=4, collect_time=0.3, learn_time=0.1,
               loss_dict={"surrogate": 0.5}, learning_rate=1e-3,
               action_std=torch.ones(3), rnd_weight=None)


@pytest.mark.parametrize("world_size", [1, 3])
def test_one_line_per_iteration(world_size: int, capsys: pytest.CaptureFixture[str]) -> None:
    logger = _logger(world_size)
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
