"""ONNX export of the actor (observation normaliser included) with deployment metadata.

The graph is rsl-rl's own export module (``MLPModel.as_onnx``: normaliser, MLP and the
distribution's deterministic output; input ``obs``, output ``actions``), so it follows
rsl-rl's models as they change; this module only adds what a robot needs beside it."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from contactmimic.rl.deploy_contract import deploy_metadata, write_scene_xml

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

SCENE_FILE = "scene.xml"
"""Written beside the ONNX file: the scene the policy was trained in, as one MJCF."""


# Any: rsl-rl's actor
def export_onnx(actor: Any, env: ManagerBasedRLEnv, task: str, path: Path) -> Path:
    """Write ``path`` (input 'obs' (1, n), output 'actions' (1, 29)) with the deployment
    contract as metadata (``rl/deploy_contract.py``: joints, PD gains, effort limits, action
    scale and offset, the actor observation term by term, rates, contact and failure
    definitions), and the scene beside it (``scene.xml``)."""
    import onnx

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
    meta = deploy_metadata(env, task)
    for k, v in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.save(model, str(path))
    write_scene_xml(env, path.parent / SCENE_FILE)
    return path
