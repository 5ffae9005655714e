"""ONNX export of the actor (observation normaliser included) with deployment metadata.

The graph is rsl-rl's own export module (``MLPModel.as_onnx``: normaliser, MLP and the
distribution's deterministic output; input ``obs``, output ``actions``), so it follows
rsl-rl's models as they change; this module only adds what a robot needs beside it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def export_onnx(actor: Any, env: ManagerBasedRLEnv, task: str, path: Path) -> Path:
    """Write ``path`` (input 'obs' (1, n), output 'actions' (1, 29)) and its metadata:
    joint names, PD gains, effort limits, action scale, default joint positions, the actor
    observation layout and the control period."""
    import onnx

    from contactmimic.robots.g1 import constants as g1

    module = actor.as_onnx().to("cpu").eval()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(
        module,
        module.get_dummy_inputs(),
        str(path),
        input_names=module.input_names,
        output_names=module.output_names,
        opset_version=18,
        # The TorchScript exporter: the default (dynamo) one needs onnxscript, which is no
        # dependency of this package.
        dynamo=False,
    )
    model = onnx.load(str(path))
    layout = env.observation_manager.describe()["actor"]
    meta = {
        "task": task,
        "joint_names": ",".join(env.robot.joint_names),
        "kp": json.dumps(list(g1.KP)),
        "kd": json.dumps(list(g1.KD)),
        "effort": json.dumps(list(g1.EFFORT)),
        "action_scale": json.dumps(
            [float(x) for x in env.action_manager.terms["joint_pos"].scale.tolist()]
        ),
        "default_joint_pos": json.dumps(list(env.cfg.robot.default_joint_pos)),
        "observation_layout": json.dumps(layout),
        "control_dt": str(env.step_dt),
    }
    for k, v in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.save(model, str(path))
    return path
