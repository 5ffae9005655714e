"""The exported ONNX policy acts as the torch policy does (onnx's reference evaluator)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from policy_helpers import perturbed_actor

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.rl.export import export_onnx

TASK = "Track-Stand-Squat"


# ELU's numpy form evaluates expm1 on both branches: overflow on the unused one is harmless.
@pytest.mark.filterwarnings("ignore:overflow encountered in expm1:RuntimeWarning")
def test_onnx_actions_match_the_torch_policy(tracking_env: ManagerBasedRLEnv,
                                             tmp_path: Path) -> None:
    import onnx
    from onnx.reference import ReferenceEvaluator

    actor = perturbed_actor(tracking_env, TASK, seed=1, obs_scale=3.0, obs_shift=1.0,
                            weight_noise=0.1)
    obs = tracking_env.get_observations()
    path = export_onnx(actor, tracking_env, TASK, tmp_path / "policy.onnx")

    with torch.no_grad():
        expected = actor(obs).numpy()
    evaluator = ReferenceEvaluator(str(path))
    flat = obs["actor"].numpy().astype(np.float32)
    got = np.concatenate([evaluator.run(None, {"obs": row[None]})[0] for row in flat])
    assert got.shape == expected.shape == (tracking_env.num_envs, 29)
    assert np.abs(expected).max() > 1e-3
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-5)
    meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert len(json.loads(meta["action_scale"])) == 29 and meta["task"] == TASK
    robot = tracking_env.cfg.robot
    for key, values in (("kp", robot.kp), ("kd", robot.kd), ("effort", robot.effort)):
        assert json.loads(meta[key]) == list(values)  # the RobotCfg's doubles, bit for bit


def test_the_rsl_rl_floor_has_the_export_call_we_make() -> None:
    """``rl/export.py`` calls ``as_onnx()`` with no argument, which rsl-rl-lib declares so from
    5.5.2 on (5.0-5.5.1: ``as_onnx(self, verbose)``): the declared floor must not admit the
    older releases, and the installed one must take the call."""
    import inspect
    import re
    from pathlib import Path

    from rsl_rl.models.mlp_model import MLPModel

    text = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    floor = re.search(r'"rsl-rl-lib>=([0-9.]+),<6"', text)
    assert floor is not None, "rsl-rl-lib is declared as >=X,<6"
    assert tuple(int(x) for x in floor.group(1).split(".")) >= (5, 5, 2)
    params = inspect.signature(MLPModel.as_onnx).parameters
    assert all(p.default is not p.empty for n, p in params.items() if n != "self")
