"""Author the G1 stand -> squat -> hold -> rise -> stand clip (format v1, 50 fps).

    python tools/make_stand_squat_clip.py --out data/humoto_clips/stand_squat.npz --duration 8

Joint angles blend between the default standing pose and a squat pose with a minimum-jerk
profile. Per frame, C MuJoCo forward kinematics places the root so that the feet stay flat,
fixed on the ground: the pelvis pitch levels the soles, the root height puts the lowest foot
collision point at z = 0 and the root xy keeps the midpoint of the two ankle_roll_link
origins at its frame-0 position. The squat ankle pitch is chosen (bisection) so that the
centre of mass is over the middle of the soles. Velocities are central finite differences.
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np

from contactmimic.cli.args import Parser, positive_float, summary
from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import MotionClip, default_metadata, load_clip, save_clip
from contactmimic.motion.fk import clip_from_poses
from contactmimic.robots.g1 import constants as g1

FPS = 50.0
# Phase durations (s) for the default 8 s clip; other durations scale them proportionally.
PHASES = (("stand", 1.0), ("down", 2.0), ("hold", 1.5), ("up", 2.0), ("stand", 1.5))
SQUAT_POSE = {  # joint -> angle (rad); both sides unless prefixed. Ankle pitch is solved.
    "hip_pitch": -1.1,
    "knee": 1.6,
    "waist_pitch": 0.15,
    "shoulder_pitch": -0.9,
    "elbow": 0.3,
}
SOLE_CENTRE_X = 0.5 * (-0.064 + 0.142)  # footprint middle in the ankle_roll frame (m)


def min_jerk(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


def squat_profile(num_frames: int, duration: float) -> np.ndarray:
    """Blend weight s in [0, 1] per frame (0 = stand, 1 = squat)."""
    t = np.arange(num_frames) / FPS
    scale = duration / sum(d for _, d in PHASES)
    s = np.zeros(num_frames)
    start = 0.0
    for name, d in PHASES:
        d *= scale
        x = (t - start) / d
        inside = (t >= start) & (t <= start + d)
        if name == "down":
            s[inside] = min_jerk(x[inside])
        elif name == "hold":
            s[inside] = 1.0
        elif name == "up":
            s[inside] = 1.0 - min_jerk(x[inside])
        start += d
    return s


class Posture:
    """Forward kinematics of the G1 with the feet-flat, feet-fixed root placement."""

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(g1.MJCF_PATH))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in g1.JOINT_NAMES])
        self.feet = [m.body(n).id for n in g1.FEET_BODIES]
        self.foot_geoms = [
            g
            for g in range(m.ngeom)
            if m.geom_bodyid[g] in self.feet and (m.geom_contype[g] or m.geom_conaffinity[g])
        ]
        if not self.foot_geoms:
            raise ContactMimicError(f"{g1.MJCF_PATH}: no foot collision geoms on {g1.FEET_BODIES}")
        self.pelvis = m.body("pelvis").id
        self.feet_xy0: np.ndarray | None = None

    def _fk(self, joints: np.ndarray, pitch: float, xyz: np.ndarray) -> None:
        qpos = self.data.qpos
        qpos[:] = 0.0
        qpos[:3] = xyz
        qpos[3:7] = (np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0)
        qpos[self.qadr] = joints
        mujoco.mj_kinematics(self.model, self.data)

    def _lowest_foot_z(self) -> float:
        m, d = self.model, self.data
        low = np.inf
        for g in self.foot_geoms:
            centre, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
                z = d.geom_xpos[g, 2] - m.geom_size[g, 0]
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
                axis_z = d.geom_xmat[g].reshape(3, 3)[2, 2] * m.geom_size[g, 1]
                z = d.geom_xpos[g, 2] - abs(axis_z) - m.geom_size[g, 0]
            else:  # box (exact) or other shapes via their local bounding box corners
                signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
                corners = (centre + signs * half) @ d.geom_xmat[g].reshape(3, 3).T
                z = d.geom_xpos[g, 2] + corners[:, 2].min()
            low = min(low, float(z))
        return low

    def place(self, joints: np.ndarray) -> None:
        """Set qpos for ``joints`` with level soles touching z = 0 and fixed feet xy."""
        pitch = 0.0
        for _ in range(3):  # sole pitch is linear in the pelvis pitch: converges at once
            self._fk(joints, pitch, np.zeros(3))
            r = self.data.xmat[self.feet].reshape(-1, 3, 3)
            pitch -= float(np.mean(np.arctan2(r[:, 0, 2], r[:, 2, 2])))
        self._fk(joints, pitch, np.zeros(3))
        feet_xy = self.data.xpos[self.feet, :2].mean(axis=0)
        if self.feet_xy0 is None:
            self.feet_xy0 = feet_xy.copy()
        xyz = np.array([*(self.feet_xy0 - feet_xy), -self._lowest_foot_z()])
        self._fk(joints, pitch, xyz)

    def com_offset_x(self, joints: np.ndarray) -> float:
        """CoM x minus the sole-centre x (mean of both feet), after ``place``."""
        self.place(joints)
        d = self.data
        mujoco.mj_comPos(self.model, d)
        com = d.subtree_com[self.pelvis]
        sole = d.xpos[self.feet] + d.xmat[self.feet].reshape(-1, 3, 3)[:, :, 0] * SOLE_CENTRE_X
        return float(com[0] - sole[:, 0].mean())


def pose_vector(overrides: dict[str, float]) -> np.ndarray:
    q = np.array(g1.DEFAULT_JOINT_POS, dtype=np.float64)
    for i, name in enumerate(g1.JOINT_NAMES):
        short = name.removesuffix("_joint").removeprefix("left_").removeprefix("right_")
        if name.removesuffix("_joint") in overrides:
            q[i] = overrides[name.removesuffix("_joint")]
        elif short in overrides:
            q[i] = overrides[short]
    return q


def solve_squat_pose(posture: Posture) -> np.ndarray:
    """Squat joints with the ankle pitch that puts the CoM over the middle of the soles."""
    lo, hi = -0.85, -0.2  # ankle pitch search range (joint range -0.873 .. 0.524)

    def offset(ankle: float) -> float:
        return posture.com_offset_x(pose_vector({**SQUAT_POSE, "ankle_pitch": ankle}))

    if offset(lo) < 0.0:  # even full dorsiflexion leaves the CoM behind: take the limit
        return pose_vector({**SQUAT_POSE, "ankle_pitch": lo})
    for _ in range(40):  # more dorsiflexion (more negative) moves the CoM forward
        mid = 0.5 * (lo + hi)
        if offset(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return pose_vector({**SQUAT_POSE, "ankle_pitch": 0.5 * (lo + hi)})


def make_clip(duration: float) -> MotionClip:
    if duration < 2.0:
        raise ContactMimicError(f"--duration {duration} is too short; use at least 2 seconds")
    num_frames = round(duration * FPS) + 1
    posture = Posture()
    stand = np.array(g1.DEFAULT_JOINT_POS, dtype=np.float64)
    posture.place(stand)  # fixes the feet xy of frame 0
    squat = solve_squat_pose(posture)
    s = squat_profile(num_frames, duration)[:, None]
    joint_pos = (1.0 - s) * stand + s * squat

    m, d = posture.model, posture.data
    body_pos = np.zeros((num_frames, m.nbody - 1, 3))
    body_quat = np.zeros((num_frames, m.nbody - 1, 4))
    for t in range(num_frames):
        posture.place(joint_pos[t])
        body_pos[t] = d.xpos[1:]
        body_quat[t] = d.xquat[1:]
    body_quat /= np.linalg.norm(body_quat, axis=-1, keepdims=True)

    return clip_from_poses(
        FPS,
        g1.JOINT_NAMES,
        joint_pos,
        [m.body(i).name for i in range(1, m.nbody)],
        body_pos,
        body_quat,
        root_index=posture.pelvis - 1,
        contact_body_names=tuple(g1.CONTACT_BODIES),
        metadata=default_metadata(
            source="authored: tools/make_stand_squat_clip.py",
            description=f"G1 stand, squat down, hold, rise, stand ({duration:g} s at 50 fps); "
            "feet flat and fixed on the ground",
        ),
    )


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=summary(__doc__))
    parser.add_argument("--out", type=Path, default=Path("data/humoto_clips/stand_squat.npz"))
    parser.add_argument("--duration", type=positive_float, default=8.0, help="seconds (default 8)")
    args = parser.parse_args(argv)
    try:
        path = save_clip(make_clip(args.duration), args.out)
        clip = load_clip(path, expected_joint_names=g1.JOINT_NAMES)
    except ContactMimicError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(
        f"wrote {path}: {clip.num_frames} frames, {clip.duration:g} s, "
        f"pelvis z {clip.root_pos[:, 2].min():.3f}..{clip.root_pos[:, 2].max():.3f} m, "
        f"{path.stat().st_size / 1024:.0f} KiB"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
