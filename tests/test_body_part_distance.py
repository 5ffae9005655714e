"""d(b, p) on device (``sim/body_part_distance.py``) against MuJoCo's ``mj_geomDistance`` on
the shipped clips, and the label / far-clip facts the contact rewards rely on."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from contactmimic.motion.clip import MotionClip as Clip
from contactmimic.motion.clip import load_clip
from contactmimic.motion.far_variants import FAR_INFLATIONS_M, far_clip_stem
from contactmimic.objects.mjcf import object_mocap_id, object_qpos_adr
from contactmimic.objects.serialize import object_from_dict, scene_objects_from_metadata
from contactmimic.registry import get_task
from contactmimic.retarget.labels import DEFAULT_APPROACH, contact_distances, origin_distances
from contactmimic.robots.g1 import constants as g1
from contactmimic.sim.body_part_distance import BodyPartDistance
from contactmimic.sim.robot import RobotView
from contactmimic.sim.scene import compile_scene
from contactmimic.sim.simulator import SimCfg, Simulator
from contactmimic.tasks.contact.settings import registered_motions

MOTIONS = {m.name: (Path(m.clip).stem, m.far_clip is not None) for m in registered_motions()}
"""Task -> (clip stem, has far variants), for every motion of the contact family."""
FRAMES = 24  # frames per clip evaluated (worlds of one simulator)


@cache
def _scene(task: str) -> mujoco.MjModel:
    return compile_scene(get_task(task).env_cfg().scene)


def _clip(stem: str) -> Clip:
    return load_clip(f"data/humoto_clips/{stem}.npz")


def _frames(clip: Clip) -> np.ndarray:
    """Labelled frames first (where contact is made), then evenly spread ones."""
    labelled = np.flatnonzero(clip.contact_labels.reshape(clip.num_frames, -1).any(-1))
    half = FRAMES // 2
    pick = labelled[np.linspace(0, len(labelled) - 1, half).astype(int)] if len(labelled) else []
    rest = np.linspace(0, clip.num_frames - 1, FRAMES - len(pick)).astype(int)
    return np.sort(np.concatenate([np.asarray(pick, dtype=int), rest]))


def _device_distance(task: str, clip: Clip, frames: np.ndarray) -> tuple[np.ndarray, Simulator]:
    """d(b, p) of ``frames`` of ``clip``, one world per frame, from the warp kernel; the
    columns of every object of the clip's scene side by side, as its labels."""
    mjm = _scene(task)
    obj = object_from_dict(clip.metadata["object"])
    sim = Simulator(mjm, len(frames), "cpu", SimCfg())
    robot = RobotView(sim, g1.JOINT_NAMES, "pelvis")
    dists = [BodyPartDistance(sim, o, clip.contact_body_names, g1.CONTACT_GEOMS)
             for o in scene_objects_from_metadata(clip.metadata)]
    for dist in dists:
        sim.add_kinematics_hook(dist.compute)
    every = torch.ones(len(frames), dtype=torch.bool)
    t = torch.as_tensor(frames)
    f32 = lambda a: torch.as_tensor(a[t], dtype=torch.float32)  # noqa: E731
    zero = torch.zeros(len(frames), 3)
    robot.write_root_state(every, f32(clip.root_pos), f32(clip.root_quat), zero, zero)
    robot.write_joint_state(every, f32(clip.joint_pos), torch.zeros(len(frames), 29))
    poses = clip.object_pose
    if poses is None:  # a fixed object stays where its description puts it
        poses = np.tile(np.array([*obj.pos, *obj.quat]), (clip.num_frames, 1))
    pose = f32(poses)
    if obj.fixed:
        k = object_mocap_id(mjm, obj)
        sim.mocap_pos[:, k], sim.mocap_quat[:, k] = pose[:, :3], pose[:, 3:]
    else:
        a = object_qpos_adr(mjm, obj)
        sim.qpos[:, a : a + 7] = pose
    sim.forward_kinematics()
    return np.concatenate([dist.value.numpy() for dist in dists], axis=-1), sim


def _host_distance(task: str, clip: Clip, sim: Simulator, distmax: float) -> np.ndarray:
    qpos = sim.qpos.numpy().astype(np.float64)
    frames_pose = np.concatenate([sim.mocap_pos.numpy(), sim.mocap_quat.numpy()], -1)
    out = []
    for obj in scene_objects_from_metadata(clip.metadata):
        pose = frames_pose[:, object_mocap_id(_scene(task), obj)] if obj.fixed else None
        out.append(contact_distances(_scene(task), qpos, obj, clip.contact_body_names,
                                     g1.CONTACT_GEOMS, object_pose=pose, distmax=distmax))
    return np.concatenate(out, axis=-1)


@pytest.mark.parametrize("task", list(MOTIONS))
def test_distance_matches_mujoco_and_labels(task: str) -> None:
    stem, has_far = MOTIONS[task]
    clip = _clip(stem)
    frames = _frames(clip)
    d, sim = _device_distance(task, clip, frames)
    distmax = 0.3
    ref = _host_distance(task, clip, sim, distmax)
    # the same gap as MuJoCo's geom distance (0 where MuJoCo reports overlap)
    np.testing.assert_allclose(np.minimum(d, distmax), np.clip(ref, 0.0, None), atol=2e-3)
    # labelled (body, part) pairs of these frames touch (d <= 1 cm), or are the approach or
    # release of a contact: the body origin within the reward's delta (5 cm) of the part
    labels = clip.contact_labels[frames].astype(bool)
    assert labels.any()
    qpos = sim.qpos.numpy().astype(np.float64)
    origins = []
    for obj in scene_objects_from_metadata(clip.metadata):
        pose = None
        if obj.fixed:
            k = object_mocap_id(_scene(task), obj)
            pose = np.concatenate([sim.mocap_pos.numpy()[:, k], sim.mocap_quat.numpy()[:, k]], -1)
        origins.append(origin_distances(_scene(task), qpos, obj, clip.contact_body_names, pose))
    origin = np.concatenate(origins, axis=-1)
    ok = (d <= 0.01 + 1e-3) | (origin < DEFAULT_APPROACH)
    assert ok[labels].all(), (d[labels & ~ok], origin[labels & ~ok])
    assert (d[labels] <= 0.01 + 1e-3).mean() > 0.8  # most labelled pairs touch
    if not has_far:
        return
    for delta in FAR_INFLATIONS_M:
        far = _clip(far_clip_stem(stem, delta))
        inflation = float(far.metadata["inflation_m"])
        assert inflation == pytest.approx(delta)
        d_far, _ = _device_distance(task, far, frames)
        b = [far.contact_body_names.index(x) for x in far.metadata["target_bodies"]]
        p = [far.object_part_names.index(x) for x in far.metadata["target_parts"]]
        target = d_far[:, b][:, :, p]
        # the far keypoints keep the target bodies at least the inflation away (small slack
        # for the IK's soft limits)
        assert target.min() >= inflation - 0.01, (delta, target.min())


def test_crafted_gap_of_a_capsule_above_a_box() -> None:
    """The pelvis capsule (radius 0.075, axis along y, 0.115 m below the pelvis origin) held
    0.30 m above the seat's top face: d = 0.30 exactly, and 0 when pressed into it."""
    task = "Sit-And-Squat"
    clip = _clip("sit_and_squat")
    _, sim = _device_distance(task, clip, np.array([0, 0]))
    obj = object_from_dict(clip.metadata["object"])
    seat = obj.parts["seat"][0]
    k = object_mocap_id(_scene(task), obj)
    top = sim.mocap_pos[0, k] + torch.tensor([seat.pos[0], seat.pos[1], seat.pos[2] + seat.size[2]])
    robot = RobotView(sim, g1.JOINT_NAMES, "pelvis")
    upright = torch.tensor([[1.0, 0.0, 0.0, 0.0]] * 2)
    lift = torch.tensor([[0.0, 0.0, 0.115 + 0.075 + 0.30], [0.0, 0.0, 0.115 + 0.075 - 0.02]])
    zero = torch.zeros(2, 3)
    robot.write_root_state(torch.ones(2, dtype=torch.bool), top + lift, upright, zero, zero)
    sim.forward_kinematics()
    pelvis = clip.contact_body_names.index("pelvis")
    seat_i = obj.part_names.index("seat")
    dist = BodyPartDistance(sim, obj, clip.contact_body_names, g1.CONTACT_GEOMS)
    dist.compute()
    assert dist.value[0, pelvis, seat_i] == pytest.approx(0.30, abs=1e-4)
    assert dist.value[1, pelvis, seat_i] == 0.0
