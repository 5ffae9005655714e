"""ONNX export of the actor (observation normaliser included) with deployment metadata."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch


class _Deterministic(torch.nn.Module):
    def __init__(self, actor: Any) -> None:
        super().__init__()
        self.normalizer = actor.obs_normalizer
        self.mlp = actor.mlp
        self.head = (
            actor.distribution.as_deterministic_output_module()
            if actor.distribution is not None
            else torch.nn.Identity()
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.mlp(self.normalizer(obs)))


def export_onnx(actor: Any, env: Any, task: str, path: Path) -> Path:
    """Write ``path`` (input 'obs' (1, n), output 'actions' (1, 29)) and its metadata."""
    import onnx

    from contactmimic.robots.g1 import constants as g1

    module = _Deterministic(actor).to("cpu").eval()
    obs_dim = int(env.get_observations()["actor"].shape[-1])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(
        module,
        (torch.zeros(1, obs_dim),),
        str(path),
        input_names=["obs"],
        output_names=["actions"],
        opset_version=18,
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
