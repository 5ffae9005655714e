"""Shared fixtures. The warp kernel cache is pointed at the repository before anything
imports warp, so CPU kernels compile once (~minutes on a 2-core CI box) and are reused;
MuJoCo's offscreen GL backend is chosen before anything imports mujoco (EGL, as cm-play)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
import torch  # noqa: E402
import warp as wp  # noqa: E402

wp.config.quiet = True  # no per-module "load took" lines in the test output
torch.set_num_threads(1)  # as the CLIs on a CPU (utils/runtime.py: CPU_TORCH_THREADS)

from contactmimic.envs.rl_env import ManagerBasedRLEnv  # noqa: E402
from contactmimic.registry import get_task  # noqa: E402

TRACKING_TASK = "Track-Stand-Squat"
TRACKING_NUM_ENVS = 4


@pytest.fixture(scope="session")
def tracking_env() -> Iterator[ManagerBasedRLEnv]:
    """ONE Track-Stand-Squat env (4 worlds, CPU) shared by every test of the session.

    Tests must not assume a fresh state: call ``env.reset()`` where it matters, and put
    back anything changed by hand (see ``test_env.py``)."""
    torch.manual_seed(0)
    env = ManagerBasedRLEnv(
        get_task(TRACKING_TASK).env_cfg(), num_envs=TRACKING_NUM_ENVS, device="cpu"
    )
    yield env
    env.close()


@pytest.fixture(scope="session")
def warp_tracking_env() -> Iterator[ManagerBasedRLEnv]:
    """``tracking_env`` on mujoco-warp physics (the CPU default is MuJoCo's C library), for
    the tests of what only mujoco-warp runs: the code a CUDA graph of the step replays, and
    the divergence guard after mujoco-warp's own substeps."""
    torch.manual_seed(0)
    cfg = get_task(TRACKING_TASK).env_cfg()
    cfg.sim.physics = "mujoco-warp"
    env = ManagerBasedRLEnv(cfg, num_envs=TRACKING_NUM_ENVS, device="cpu")
    yield env
    env.close()


@pytest.fixture(scope="session")
def sit_eval_env() -> Iterator[ManagerBasedRLEnv]:
    """ONE Sit-And-Squat env (2 worlds, CPU) as cm-eval builds it (no observation noise, no
    pushes), shared by the evaluation tests of the session; each trajectory set starts its
    episodes itself."""
    from contactmimic.rl.policy_loader import PlaySettings, env_cfg_for_run

    torch.manual_seed(0)
    spec = get_task("Sit-And-Squat")
    cfg = env_cfg_for_run(spec, {}, PlaySettings(num_envs=2, obs_noise=False))
    env = ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")
    yield env
    env.close()
