"""Offscreen MuJoCo rendering of world 0 into an MP4 (imageio-ffmpeg ships ffmpeg)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import torch

from contactmimic.managers.command_protocols import ContactReference, ReferenceCommand
from contactmimic.utils.render import (  # noqa: F401  (re-exported for the video tools)
    DEFAULT_AZIMUTH,
    SIDE_OFFSET,
    open_renderer,
    side_azimuth,
    tracking_camera,
    write_mp4,
)

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

def video_camera(env: ManagerBasedRLEnv, distance: float = 3.0,
                 elevation: float = -15.0) -> mujoco.MjvCamera:
    """A camera that follows world 0's pelvis. With an object in the scene it is placed
    from where the robot stands at the first frame: looking ``SIDE_OFFSET`` degrees off the
    robot-to-object direction, the scene's first object (a wall-like board behind the
    robot's back does not hide the robot)."""
    cam = tracking_camera(env.robot.root_body_id, distance, elevation)
    first = next(iter(env.scene.objects.values()), None)
    if first is not None:
        robot = env.sim.xpos[0, env.robot.root_body_id, :2].detach().cpu().numpy()
        obj = env.sim.xpos[0, first.body_id, :2].detach().cpu().numpy()
        cam.azimuth = side_azimuth(robot, obj)
    return cam


class VideoRecorder:
    """Copies world 0 from the device, renders it with a camera that follows the pelvis
    (``video_camera``), draws the reference keypoints (green) and, if given, per-body
    markers."""

    def __init__(self, env: ManagerBasedRLEnv, path: Path, width: int = 640,
                 height: int = 480) -> None:
        self.env = env
        self.path = Path(path)
        self.model = env.mj_model
        self.data = mujoco.MjData(self.model)
        self.renderer = open_renderer(self.model, height, width)
        self.camera = video_camera(env)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 0
        for g in (0, 1, 2):
            self.option.geomgroup[g] = 1
        self.frames: list[np.ndarray] = []

    def capture(
        self, markers: list[tuple[np.ndarray, tuple[float, float, float, float]]] | None = None
    ) -> None:
        self.data.qpos[:] = self.env.sim.qpos[0].detach().cpu().numpy()
        self.data.qvel[:] = self.env.sim.qvel[0].detach().cpu().numpy()
        if self.model.nmocap:
            self.data.mocap_pos[:] = self.env.sim.mocap_pos[0].detach().cpu().numpy()
            self.data.mocap_quat[:] = self.env.sim.mocap_quat[0].detach().cpu().numpy()
        mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera=self.camera, scene_option=self.option)
        for pos, rgba in markers or []:
            self._sphere(pos, 0.03, rgba)
        self.frames.append(self.renderer.render().copy())

    def _sphere(self, pos: np.ndarray, radius: float, rgba: tuple[float, ...]) -> None:
        scn = self.renderer.scene
        if scn.ngeom >= scn.maxgeom:
            return
        mujoco.mjv_initGeom(
            scn.geoms[scn.ngeom],
            mujoco.mjtGeom.mjGEOM_SPHERE,
            np.array([radius, 0, 0]),
            np.asarray(pos, dtype=np.float64),
            np.eye(3).flatten(),
            np.asarray(rgba, dtype=np.float32),
        )
        scn.ngeom += 1

    def save(self, fps: float) -> Path:
        return write_mp4(self.path, self.frames, fps)


def reference_markers(env: ManagerBasedRLEnv) -> list[tuple[np.ndarray, Any]]:
    """Green spheres at the reference keypoints of world 0 (re-expressed around the robot)."""
    term = env.command_manager.find_optional(ReferenceCommand)
    if term is None:
        return []
    pts: torch.Tensor = term.body_pos_relative_w[0].detach().cpu()
    return [(p.numpy(), (0.1, 0.9, 0.2, 0.6)) for p in pts]


def contact_markers(env: ManagerBasedRLEnv) -> list[tuple[np.ndarray, Any]]:
    """World 0 of a contact task: a yellow sphere above each body whose contact is commanded,
    a red one on each body actually touching the object (|F| > 1 N)."""
    term = env.command_manager.find_optional(ContactReference)
    contacts = env.scene.contacts
    if contacts is None or term is None:
        return []
    pos = env.robot.body_pos_w(contacts.contact_body_ids)[0].detach().cpu().numpy()
    commanded = term.contact_command[0].detach().cpu().numpy() > 0.5
    actual = contacts.in_contact()[0].any(-1).detach().cpu().numpy()
    out = [(p + np.array([0.0, 0.0, 0.12]), (1.0, 0.85, 0.1, 0.9))
           for p, c in zip(pos, commanded, strict=True) if c]
    out += [(p, (0.95, 0.1, 0.1, 0.9)) for p, a in zip(pos, actual, strict=True) if a]
    return out
