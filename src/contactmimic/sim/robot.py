"""Named, batched access to the floating-base robot in the simulator."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.sim.simulator import Simulator
from contactmimic.utils.math import quat_apply_inverse

_GRAVITY_W = (0.0, 0.0, -1.0)


GAIN_RTOL = 1e-7
"""Relative tolerance of ``check_robot_gains``: the MJCF writes each gain with 9 significant
digits, so a gain parsed from it and the same gain computed in double precision differ by up
to 5e-9 of their value (the G1: 2.1e-9 at most)."""


@dataclass(kw_only=True)
class RobotCfg:
    """A floating-base robot: its MJCF, joints, default pose, PD gains and the bodies the
    recipes name; the scene's ``SceneCfg.robot``. Each robot package gives its own
    (``robot_cfg()``); the recipes read the robot's facts from here.

    The MJCF is what the simulator runs: its position servos carry the gains. ``kp``, ``kd``
    and ``effort`` are the same numbers for what runs outside the simulator (the deploy
    contract) and are checked against the compiled model when a scene compiles
    (``check_robot_gains``), not written into it: the MJCF's text holds 9 significant digits,
    so no gain parsed from it equals the double-precision value bit for bit (the G1: 0 of 29
    kp, 0 of 29 kd; the efforts are whole numbers and agree). Written into the spec, the
    gains leave mujoco-warp's float32 model unchanged but change MuJoCo's float64 one (the
    ``mujoco`` physics steps differently in its last bits), and the exported scene.xml would
    no longer be the shipped MJCF's numbers."""

    mjcf: Path
    """The robot's MJCF (position servos, one per joint)."""
    joint_names: tuple[str, ...]
    """The actuated joints, in action order."""
    root_body: str
    """The body of the free joint."""
    default_joint_pos: tuple[float, ...]
    default_root_height: float
    kp: tuple[float, ...]
    """Per joint, the servo's stiffness (N m/rad): the MJCF's actuator ``kp``."""
    kd: tuple[float, ...]
    """Per joint, the servo's damping (N m s/rad): the MJCF's actuator ``kv``."""
    effort: tuple[float, ...]
    """Per joint, the torque limit (N m): the MJCF's actuator ``forcerange``."""
    action_scale: tuple[float, ...]
    """Per joint, the joint-position action's scale (rad per unit action)."""
    anchor_body: str
    """The body whose pose the tracking reference is anchored to."""
    tracked_bodies: tuple[str, ...]
    """The keypoint bodies the tracking rewards and observations follow."""
    soft_joint_limit_factor: float = 0.9
    contact_bodies: tuple[str, ...] = ()
    """The contact-capable bodies B: the rows of every (body, part) contact array."""
    contact_geoms: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    """Per contact body, the collision geoms whose contacts count as that body's."""
    end_effector_bodies: tuple[str, ...] = ()
    """Feet and hands: the bodies whose height ends a tracking episode."""
    undesired_contact_exempt: tuple[str, ...] = ()
    """Bodies with collision geometry that may touch the floor (the rest is penalised)."""
    key_joints: Mapping[str, str] = field(default_factory=dict)
    """The robot's joint for each key joint the evaluation names by its role (the paper's
    tables: "hip", "waist pitch", ...; ``eval/paper.py::paper_key_joint``)."""

    def __post_init__(self) -> None:
        missing = [b for b in self.contact_bodies if not self.contact_geoms.get(b)]
        if missing:
            raise ContactMimicError(
                f"RobotCfg: contact bodies {missing} have no collision geoms; list them in "
                "RobotCfg.contact_geoms")
        n = len(self.joint_names)
        for name in ("default_joint_pos", "kp", "kd", "effort", "action_scale"):
            if len(getattr(self, name)) != n:
                raise ContactMimicError(
                    f"RobotCfg.{name} has {len(getattr(self, name))} values for "
                    f"{n} joints; give one per RobotCfg.joint_names entry")


@functools.cache
def _compiled(mjcf: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(mjcf)


def robot_model(cfg: RobotCfg) -> mujoco.MjModel:
    """The robot's MJCF alone, compiled once per file: for name and geometry lookups at
    config time (read it, do not change it)."""
    path = Path(cfg.mjcf)
    if not path.is_file():
        raise ContactMimicError(
            f"robot model {path} not found; pass an existing MJCF path in RobotCfg.mjcf")
    return _compiled(str(path.resolve()))


def check_robot_gains(model: mujoco.MjModel, cfg: RobotCfg) -> None:
    """One error line unless each joint's actuator in ``model`` is a position servo with the
    cfg's kp, kd (relative ``GAIN_RTOL``) and effort limit."""
    for i, joint in enumerate(cfg.joint_names):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        act = [a for a in range(model.nu) if model.actuator_trnid[a, 0] == jid]
        if jid < 0 or len(act) != 1:
            raise ContactMimicError(
                f"joint '{joint}' needs exactly one actuator in {cfg.mjcf}; add a position "
                "servo for it")
        a = act[0]
        lo, hi = ((-float(model.actuator_forcerange[a, 0]), float(model.actuator_forcerange[a, 1]))
                  if model.actuator_forcelimited[a] else (math.inf, math.inf))
        for what, mjcf_value, cfg_value in (
            ("kp", float(model.actuator_gainprm[a, 0]), cfg.kp[i]),
            ("kp", -float(model.actuator_biasprm[a, 1]), cfg.kp[i]),
            ("kd", -float(model.actuator_biasprm[a, 2]), cfg.kd[i]),
            ("effort", hi, cfg.effort[i]),
            ("effort", lo, cfg.effort[i]),
        ):
            if not math.isclose(mjcf_value, cfg_value, rel_tol=GAIN_RTOL):
                raise ContactMimicError(
                    f"joint '{joint}': the MJCF {cfg.mjcf} gives {what} {mjcf_value!r}, "
                    f"RobotCfg.{what} {cfg_value!r}; rebuild the MJCF from the robot's "
                    f"constants (tools/build_g1_mjcf.py for the G1) or fix RobotCfg.{what}")


def _as_slice(cols: Sequence[int]) -> slice | None:
    """``cols`` as a slice where they are one increasing run, else None."""
    if not cols or list(cols) != list(range(cols[0], cols[0] + len(cols))):
        return None
    return slice(cols[0], cols[0] + len(cols))


def _write_where(mask: torch.Tensor, src: torch.Tensor, dst: torch.Tensor) -> None:
    """``dst`` (a view of a state array) takes ``src`` where ``mask`` is true, in place:
    one kernel, no temporary."""
    torch.where(mask, src, dst, out=dst)


class RobotView:
    """Torch views of the robot's root, joints and bodies across worlds (no copies for
    positions; velocities of bodies are computed from ``cvel``)."""

    def __init__(self, sim: Simulator, joint_names: Sequence[str], root_body: str) -> None:
        m = sim.mj_model
        self.sim = sim
        self.joint_names = tuple(joint_names)
        qadr, dadr = [], []
        for name in self.joint_names:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ContactMimicError(f"joint '{name}' not in the model; check the robot MJCF")
            qadr.append(int(m.jnt_qposadr[jid]))
            dadr.append(int(m.jnt_dofadr[jid]))
        dev = sim.device
        self.joint_qpos_idx = torch.tensor(qadr, device=dev, dtype=torch.long)
        self.joint_dof_idx = torch.tensor(dadr, device=dev, dtype=torch.long)
        q_cols, d_cols = _as_slice(qadr), _as_slice(dadr)
        self._joint_slices = (q_cols, d_cols) if q_cols and d_cols else None
        """The joints' qpos and qvel columns as slices where both are one run each (the
        joint state is then written through views), else None."""
        self.root_body_id = int(self.body_ids([root_body])[0])
        root_jnt = int(m.body_jntadr[self.root_body_id])
        if root_jnt < 0 or m.jnt_type[root_jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ContactMimicError(f"root body '{root_body}' has no free joint")
        self.root_qpos_adr = int(m.jnt_qposadr[root_jnt])
        self.root_dof_adr = int(m.jnt_dofadr[root_jnt])
        act_ids = []
        for name in self.joint_names:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            match = [a for a in range(m.nu) if m.actuator_trnid[a, 0] == jid]
            if len(match) != 1:
                raise ContactMimicError(f"joint '{name}' needs exactly one actuator")
            act_ids.append(match[0])
        self.actuator_idx = torch.tensor(act_ids, device=dev, dtype=torch.long)
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.joint_names]
        self.joint_limits = torch.tensor(m.jnt_range[jids], device=dev, dtype=torch.float32)
        self.gravity_w = torch.tensor(_GRAVITY_W, device=dev).expand(sim.num_worlds, 3)

    def body_ids(self, names: Sequence[str]) -> torch.Tensor:
        m = self.sim.mj_model
        ids = []
        for name in names:
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            if bid < 0:
                raise ContactMimicError(f"body '{name}' not in the model; check the body names")
            ids.append(bid)
        return torch.tensor(ids, device=self.sim.device, dtype=torch.long)

    # bodies ----------------------------------------------------------------
    # ``ids`` are model body ids (``body_ids``): a (K,) tensor gives (N, K, .), an int (N, .).
    # Poses are those of the last kinematics pass (the physics step ends with one).
    def body_pos_w(self, ids: torch.Tensor | int) -> torch.Tensor:
        """World position of the bodies' origins."""
        return self.sim.xpos[:, ids]

    def body_quat_w(self, ids: torch.Tensor | int) -> torch.Tensor:
        """World orientation (w, x, y, z) of the bodies."""
        return self.sim.xquat[:, ids]

    def body_lin_vel_w(self, ids: torch.Tensor | int) -> torch.Tensor:
        """World linear velocity of the bodies' origins (from ``cvel``)."""
        return self.sim.body_lin_vel_w()[:, ids]

    def body_ang_vel_w(self, ids: torch.Tensor | int) -> torch.Tensor:
        """World angular velocity of the bodies."""
        return self.sim.body_ang_vel_w()[:, ids]

    # root ------------------------------------------------------------------
    @property
    def root_pos_w(self) -> torch.Tensor:
        return self.sim.qpos[:, self.root_qpos_adr : self.root_qpos_adr + 3]

    @property
    def root_quat_w(self) -> torch.Tensor:
        return self.sim.qpos[:, self.root_qpos_adr + 3 : self.root_qpos_adr + 7]

    @property
    def root_lin_vel_w(self) -> torch.Tensor:
        """MuJoCo's free joint: the first three dofs are the world-frame linear velocity."""
        return self.sim.qvel[:, self.root_dof_adr : self.root_dof_adr + 3]

    @property
    def root_ang_vel_b(self) -> torch.Tensor:
        """MuJoCo's free joint: the last three dofs are the body-frame angular velocity."""
        return self.sim.qvel[:, self.root_dof_adr + 3 : self.root_dof_adr + 6]

    @property
    def root_lin_vel_b(self) -> torch.Tensor:
        return quat_apply_inverse(self.root_quat_w, self.root_lin_vel_w)

    @property
    def projected_gravity_b(self) -> torch.Tensor:
        return quat_apply_inverse(self.root_quat_w, self.gravity_w)

    # joints ----------------------------------------------------------------
    @property
    def joint_pos(self) -> torch.Tensor:
        return self.sim.qpos[:, self.joint_qpos_idx]

    @property
    def joint_vel(self) -> torch.Tensor:
        return self.sim.qvel[:, self.joint_dof_idx]

    @property
    def applied_torque(self) -> torch.Tensor:
        return self.sim.actuator_force[:, self.actuator_idx]

    def write_root_state(
        self,
        env_mask: torch.Tensor,
        pos: torch.Tensor,
        quat: torch.Tensor,
        lin_vel_w: torch.Tensor,
        ang_vel_w: torch.Tensor,
    ) -> None:
        """Overwrite the root state of the worlds in ``env_mask`` (inputs are (N, .))."""
        a, d = self.root_qpos_adr, self.root_dof_adr
        m = env_mask[:, None]
        qpos, qvel = self.sim.qpos, self.sim.qvel
        _write_where(m, pos, qpos[:, a : a + 3])
        _write_where(m, quat, qpos[:, a + 3 : a + 7])
        _write_where(m, lin_vel_w, qvel[:, d : d + 3])
        _write_where(m, quat_apply_inverse(quat, ang_vel_w), qvel[:, d + 3 : d + 6])

    def add_root_velocity(self, env_mask: torch.Tensor, delta: torch.Tensor) -> None:
        """Add ``delta`` (N, 6) to the root velocity of the worlds in ``env_mask``, in the
        free joint's convention (world linear, body angular): a push."""
        d = self.root_dof_adr
        self.sim.qvel[:, d : d + 6] += delta * env_mask[:, None].float()

    def write_joint_state(
        self, env_mask: torch.Tensor, pos: torch.Tensor, vel: torch.Tensor
    ) -> None:
        m = env_mask[:, None]
        qpos, qvel = self.sim.qpos, self.sim.qvel
        if self._joint_slices is not None:
            qpos_cols, qvel_cols = self._joint_slices
            _write_where(m, pos, qpos[:, qpos_cols])
            _write_where(m, vel, qvel[:, qvel_cols])
            return
        qpos[:, self.joint_qpos_idx] = torch.where(m, pos, qpos[:, self.joint_qpos_idx])
        qvel[:, self.joint_dof_idx] = torch.where(m, vel, qvel[:, self.joint_dof_idx])

    def set_joint_targets(self, targets: torch.Tensor) -> None:
        self.sim.ctrl[:, self.actuator_idx] = targets
