"""Scene assembly with ``mujoco.MjSpec``: robot + ground + the named objects (+ editors),
and the scene's contact sensors (``SceneCfg.sensors``, read by the env's entities)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco

from contactmimic.errors import ContactMimicError
from contactmimic.objects.mjcf import object_editor
from contactmimic.sim.contact_sensors import ContactSensorCfg
from contactmimic.sim.spec_editor import ENV_CONAFFINITY, ENV_CONTYPE, SpecEditor

if TYPE_CHECKING:
    from contactmimic.objects.parts import ObjectCfg
    from contactmimic.sim.robot import RobotCfg

NO_ROBOT = ("the scene has no robot; set SceneCfg.robot (e.g. "
            "contactmimic.robots.g1.robot_cfg())")
"""The error of a scene without a robot."""


@dataclass
class SceneCfg:
    """What goes into the simulated scene: the robot, the floor, the named objects."""

    robot: RobotCfg | None = None
    """The robot entity (its MJCF, joints, gains, contact bodies; a robot package's
    ``robot_cfg()``). Every scene needs one: None is an error when the scene is built
    (``NO_ROBOT``)."""
    timestep: float = 0.005
    floor_friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    solver_iterations: int = 10
    solver_ls_iterations: int = 20
    editors: Sequence[SpecEditor] = field(default_factory=tuple)
    """Applied in order after the robot and the floor are in the spec (props, MuJoCo
    sensors)."""
    objects: dict[str, ObjectCfg] = field(default_factory=dict)
    """The scene's objects by name (``ObjectCfg.name``), added after the editors; the env
    makes each an entity (``env.scene["box"]``)."""
    sensors: dict[str, ContactSensorCfg] = field(default_factory=dict)
    """The scene's contact sensors by name: each a set of (robot body, other) pairs whose
    net contact force the env reduces once per step, read as ``env.scene.sensors[name]``."""


def build_scene_spec(cfg: SceneCfg) -> mujoco.MjSpec:
    """Robot + floor + light (+ editors) as an editable spec."""
    if cfg.robot is None:
        raise ContactMimicError(NO_ROBOT)
    path = Path(cfg.robot.mjcf)
    if not path.is_file():
        raise ContactMimicError(
            f"robot model {path} not found; pass an existing MJCF path in RobotCfg.mjcf"
        )
    spec = mujoco.MjSpec.from_file(str(path))
    spec.option.timestep = cfg.timestep
    spec.option.iterations = cfg.solver_iterations
    spec.option.ls_iterations = cfg.solver_ls_iterations

    tex = spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.32, 0.34, 0.38],
        rgb2=[0.22, 0.24, 0.28],
        width=512,
        height=512,
    )
    spec.add_texture(  # a sky over the horizon: videos showed the top fifth black
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.62, 0.72, 0.84],
        rgb2=[0.16, 0.18, 0.22],
        width=256,
        height=1536,
    )
    mat = spec.add_material(name="floor_mat", texrepeat=[8, 8], reflectance=0.1)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    world = spec.worldbody
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        friction=list(cfg.floor_friction),
        material="floor_mat",
        contype=ENV_CONTYPE,
        conaffinity=ENV_CONAFFINITY,
        condim=3,
    )
    world.add_light(
        name="sun", pos=[0, 0, 4], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8], castshadow=False
    )
    for edit in cfg.editors:
        edit(spec)
    for name, obj in cfg.objects.items():
        if name != obj.name:
            raise ContactMimicError(
                f"SceneCfg.objects['{name}'] is the object named '{obj.name}'; key each "
                f"object by its name ({{'{obj.name}': obj}})")
        object_editor(obj)(spec)
    return spec


def compile_scene(cfg: SceneCfg) -> mujoco.MjModel:
    """Compile the scene to a host MjModel (the source of the device model), its robot's gains
    checked against ``SceneCfg.robot`` (``sim/robot.py::check_robot_gains``)."""
    from contactmimic.sim.robot import check_robot_gains

    spec = build_scene_spec(cfg)
    try:
        model = spec.compile()
    except ValueError as exc:  # MuJoCo's compiler error
        raise ContactMimicError(
            f"scene failed to compile: {exc}; fix the MJCF or the editor"
        ) from exc
    assert cfg.robot is not None  # build_scene_spec's check
    check_robot_gains(model, cfg.robot)
    return model
