"""The deployment contract of a policy, read off its env: what ``policy.onnx`` carries as
metadata so that a controller with nothing of contactmimic (``contactmimic.deploy``, a robot
lab's own) can build the actor's observation, turn actions into joint targets and judge the
episode the way the env does (docs/deploy.md documents every field).

Every value is a string (ONNX metadata): numbers and lists as JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco

from contactmimic.errors import ContactMimicError
from contactmimic.managers.action_manager import JointPositionAction
from contactmimic.managers.command_protocols import ContactReference, ReferenceCommand
from contactmimic.mdp.deploy_terms import failure_fields, observation_kind

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

CONTRACT_VERSION = "1"


def _failure(env: ManagerBasedRLEnv) -> dict[str, Any]:
    """The termination thresholds the deploy check judges failure by: the fields each
    termination term declares (``@deploy_failure``), in the task's order."""
    out: dict[str, Any] = {}
    for term in env.cfg.terminations.values():
        out.update(failure_fields(term.func, term.params))
    return out


def _json(value: object) -> str:
    return json.dumps(value)


def _joint_action(env: ManagerBasedRLEnv) -> JointPositionAction:
    """The env's joint-position action term (what a deployed policy's output drives)."""
    terms = [t for t in env.action_manager.terms.values() if isinstance(t, JointPositionAction)]
    if len(terms) != 1:
        raise ContactMimicError(
            f"the deploy contract needs exactly one joint-position action term; the task has "
            f"{len(terms)} (action terms: {', '.join(env.action_manager.terms)})")
    return terms[0]


def deploy_metadata(env: ManagerBasedRLEnv, task: str) -> dict[str, str]:
    """Every metadata field of the contract for a policy of ``env``."""
    from contactmimic.objects.mjcf import part_geom_ids

    cmd = env.command_manager.find(ReferenceCommand)
    m = env.mj_model
    layout = env.observation_manager.describe()["actor"]
    group = env.cfg.observations["actor"]
    terms = []
    for (name, width), cfg in zip(layout, group.terms.values(), strict=True):
        terms.append({"name": name, "kind": observation_kind(cfg.func), "width": width,
                      "clip": list(cfg.clip) if cfg.clip else None, "scale": cfg.scale})
    act = env.robot.actuator_idx.tolist()
    meta = {
        "contract_version": CONTRACT_VERSION,
        "task": task,
        "joint_names": ",".join(env.robot.joint_names),
        "kp": _json(list(env.cfg.robot.kp)),
        "kd": _json(list(env.cfg.robot.kd)),
        "effort": _json(list(env.cfg.robot.effort)),
        "action_scale": _json([float(x) for x in _joint_action(env).scale.tolist()]),
        "default_joint_pos": _json(list(env.cfg.robot.default_joint_pos)),
        "joint_target_limits": _json([[float(v) for v in m.actuator_ctrlrange[a]]
                                      for a in act]),
        "observation_layout": _json(layout),
        "observation_terms": _json(terms),
        "control_dt": str(env.step_dt),
        "physics_dt": str(float(m.opt.timestep)),
        "root_body": env.cfg.robot.root_body,
        "anchor_body": m.body(cmd.anchor_id).name,
        "keypoint_bodies": _json(list(cmd.clip_body_names)),
        "clip": str(cmd_clip_path(env)),
        "failure": _json(_failure(env)),
    }
    if isinstance(cmd, ContactReference):
        obj = cmd.object
        several = len(env.scene) > 1
        part_geoms = {f"{o.name}/{p}" if several else p: [m.geom(int(i)).name for i in ids]
                      for o in env.scene.objects.values()
                      for p, ids in part_geom_ids(m, o.cfg).items()}
        geoms = env.cfg.robot.contact_geoms
        meta.update({
            "contact_bodies": _json(list(cmd.body_names)),
            "contact_parts": _json(list(cmd.part_names)),
            "target_bodies": _json(list(cmd.clip.metadata["target_bodies"])),
            "target_parts": _json(list(cmd.clip.metadata["target_parts"])),
            "contact_geoms": _json({b: list(geoms[b]) for b in cmd.body_names}),
            "part_geoms": _json(part_geoms),
            "contact_threshold_N": "1.0",
            "object_body": obj.name,
        })
    return meta


def cmd_clip_path(env: ManagerBasedRLEnv) -> str:
    """The main clip of the env's reference command, as the task names it (a path relative
    to the working directory or the repository, or absolute)."""
    name = env.command_manager.find_name(ReferenceCommand)
    path = None if name is None else getattr(env.cfg.commands[name], "clip_path", None)
    return "" if path is None else str(path)


def write_scene_xml(env: ManagerBasedRLEnv, path: Path) -> Path:
    """The env's scene (robot, floor, object at its compiled pose, nominal physics: no
    start-up randomisation) as one self-contained MJCF file."""
    from contactmimic.sim.scene import build_scene_spec

    spec = build_scene_spec(env.cfg.scene)
    spec.compile()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(spec.to_xml())
    check = mujoco.MjModel.from_xml_path(str(path))
    if check.nq != env.mj_model.nq or check.ngeom != env.mj_model.ngeom:
        raise RuntimeError(f"{path} does not reload to the env's model")
    return path
