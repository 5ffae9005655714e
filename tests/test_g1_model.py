"""Tests of the G1 29-DoF model (robots/g1/g1.xml) with C MuJoCo on CPU."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from contactmimic.robots.g1 import constants as c

PRIMITIVES = {
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_SPHERE),
    int(mujoco.mjtGeom.mjGEOM_BOX),
}
# Sole footprint in the ankle_roll_link frame (project facts).
SOLE_X = (-0.064, 0.142)
SOLE_Y = {"left": (-0.037, 0.036), "right": (-0.036, 0.036)}
SOLE_Z_BOTTOM = -0.035


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(c.MJCF_PATH))


def _scene(floor: bool = True) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(c.MJCF_PATH))
    if floor:
        spec.worldbody.add_geom(
            name="floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 0.05],
            contype=c.COLLISION_ENV_CONTYPE,
            conaffinity=c.COLLISION_ENV_CONAFFINITY,
        )
    return spec.compile()


def _collision_geoms(m: mujoco.MjModel) -> list[int]:
    return [i for i in range(m.ngeom) if m.geom_group[i] == c.COLLISION_GROUP]


def _lowest_z(m: mujoco.MjModel, d: mujoco.MjData, gid: int) -> float:
    size, pos = m.geom_size[gid], d.geom_xpos[gid]
    rot = d.geom_xmat[gid].reshape(3, 3)
    if m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_BOX:
        return float(pos[2] - np.abs(rot[2, :]) @ size)
    if m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return float(pos[2] - abs(rot[2, 2]) * size[1] - size[0])
    return float(pos[2] - size[0])


def _is_in_subtree(m: mujoco.MjModel, body: int, root: int) -> bool:
    while body != 0:
        if body == root:
            return True
        body = int(m.body_parentid[body])
    return root == 0


def test_compiles(model: mujoco.MjModel) -> None:
    spec = mujoco.MjSpec.from_file(str(c.MJCF_PATH))
    assert spec.modelname == "g1_29dof"
    assert model.opt.timestep == pytest.approx(0.005)
    assert model.nbody == 31  # world + 30 links
    assert model.nkey >= 1 and model.key("stand").id >= 0


def test_constants_consistent() -> None:
    n = c.NUM_JOINTS
    assert n == 29 and len(set(c.JOINT_NAMES)) == n
    assert all(name.endswith("_joint") for name in c.JOINT_NAMES)
    for seq in (c.ARMATURE, c.EFFORT, c.KP, c.KD, c.ACTION_SCALE, c.DEFAULT_JOINT_POS):
        assert len(seq) == n
    w = 2 * np.pi * c.NATURAL_FREQ_HZ
    arm = np.array(c.ARMATURE)
    np.testing.assert_allclose(c.KP, arm * w**2)
    np.testing.assert_allclose(c.KD, 2 * c.DAMPING_RATIO * arm * w)
    np.testing.assert_allclose(c.ACTION_SCALE, 0.25 * np.array(c.EFFORT) / np.array(c.KP))
    assert set(c.MOTOR_CLASS) == set(c.JOINT_NAMES)
    assert c.MOTOR_CLASS["left_knee_joint"] == "7520-22"
    assert c.MOTOR_CLASS["waist_yaw_joint"] == "7520-14"
    assert c.ARMATURE_BY_MOTOR[c.MOTOR_CLASS["left_ankle_pitch_joint"]] == pytest.approx(
        2 * c.ARMATURE_BY_MOTOR["5020"]
    )
    assert c.EFFORT[c.JOINT_NAMES.index("right_wrist_yaw_joint")] == 5.0
    assert len(c.TRACKED_BODIES) == 14 and len(c.CONTACT_BODIES) == 12
    assert set(c.CONTACT_GEOMS) == set(c.CONTACT_BODIES)
    assert set(c.UNDESIRED_CONTACT_EXEMPT) == set(c.END_EFFECTOR_BODIES)


def test_joints(model: mujoco.MjModel) -> None:
    assert model.njnt == 30
    assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.joint(0).name == "floating_base_joint"
    assert model.jnt_bodyid[0] == model.body("pelvis").id
    names = tuple(model.joint(i).name for i in range(1, model.njnt))
    assert names == c.JOINT_NAMES
    hinge = model.jnt_type[1:]
    assert np.all(hinge == mujoco.mjtJoint.mjJNT_HINGE)
    assert np.all(model.jnt_limited[1:])
    assert np.all(model.jnt_range[1:, 0] < model.jnt_range[1:, 1])
    dofs = model.jnt_dofadr[1:]
    np.testing.assert_allclose(model.dof_armature[dofs], c.ARMATURE)
    np.testing.assert_allclose(model.dof_armature[:6], 0.0)
    np.testing.assert_allclose(model.dof_damping, 0.0)
    np.testing.assert_allclose(model.dof_frictionloss, 0.0)


def test_actuators(model: mujoco.MjModel) -> None:
    assert model.nu == 29
    for i, joint in enumerate(c.JOINT_NAMES):
        jid = model.joint(joint).id
        assert model.actuator(i).name == joint
        assert model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        assert model.actuator_trnid[i, 0] == jid
        assert model.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_FIXED
        assert model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_AFFINE
        assert model.actuator_gainprm[i, 0] == pytest.approx(c.KP[i], rel=1e-6)
        np.testing.assert_allclose(
            model.actuator_biasprm[i, :3], [0.0, -c.KP[i], -c.KD[i]], rtol=1e-6
        )
        assert model.actuator_forcelimited[i]
        np.testing.assert_allclose(model.actuator_forcerange[i], [-c.EFFORT[i], c.EFFORT[i]])
        assert model.actuator_ctrllimited[i]
        np.testing.assert_allclose(model.actuator_ctrlrange[i], model.jnt_range[jid])


def test_total_mass(model: mujoco.MjModel) -> None:
    total = float(model.body_subtreemass[0])
    assert total == pytest.approx(33.34, rel=0.01)
    assert total == pytest.approx(c.TOTAL_MASS, rel=1e-6)


def test_primitive_geoms_only(model: mujoco.MjModel) -> None:
    assert model.nmesh == 0
    for i in range(model.ngeom):
        assert int(model.geom_type[i]) in PRIMITIVES, model.geom(i).name
        if model.geom_group[i] == c.COLLISION_GROUP:
            assert model.geom_contype[i] == c.COLLISION_ROBOT_CONTYPE
            assert model.geom_conaffinity[i] == c.COLLISION_ROBOT_CONAFFINITY
        else:
            assert model.geom_group[i] == c.VISUAL_GROUP
            assert model.geom_contype[i] == 0 and model.geom_conaffinity[i] == 0
    assert len(_collision_geoms(model)) >= 15


def test_bodies_and_sites_exist(model: mujoco.MjModel) -> None:
    names = (
        *c.TRACKED_BODIES,
        *c.CONTACT_BODIES,
        *c.FEET_BODIES,
        *c.END_EFFECTOR_BODIES,
        c.ANCHOR_BODY,
    )
    for name in names:
        assert model.body(name).id > 0
    for site in ("imu_in_pelvis", "imu_in_torso", "left_foot", "right_foot",
                 "left_palm", "right_palm", c.IMU_SITE):
        assert model.site(site).id >= 0
    assert model.site_bodyid[model.site(c.IMU_SITE).id] == model.body("pelvis").id


def test_contact_geoms_belong_to_contact_bodies(model: mujoco.MjModel) -> None:
    for body, geoms in c.CONTACT_GEOMS.items():
        assert geoms
        root = model.body(body).id
        for g in geoms:
            gid = model.geom(g).id
            assert model.geom_group[gid] == c.COLLISION_GROUP
            assert _is_in_subtree(model, int(model.geom_bodyid[gid]), root), g
    # Every geom on a contact body is listed for it.
    listed = {g for gs in c.CONTACT_GEOMS.values() for g in gs}
    for gid in _collision_geoms(model):
        if model.body(int(model.geom_bodyid[gid])).name in c.CONTACT_BODIES:
            assert model.geom(gid).name in listed


@pytest.mark.parametrize("side", ["left", "right"])
def test_foot_box_covers_sole(model: mujoco.MjModel, side: str) -> None:
    gid = model.geom(f"{side}_foot_collision").id
    assert model.geom_bodyid[gid] == model.body(f"{side}_ankle_roll_link").id
    assert model.geom_type[gid] == mujoco.mjtGeom.mjGEOM_BOX
    np.testing.assert_allclose(model.geom_quat[gid], [1, 0, 0, 0], atol=1e-9)
    pos, half = model.geom_pos[gid], model.geom_size[gid]
    lo, hi = pos - half, pos + half
    tol = 1e-6
    assert lo[0] <= SOLE_X[0] + tol and hi[0] >= SOLE_X[1] - tol
    assert lo[1] <= SOLE_Y[side][0] + tol and hi[1] >= SOLE_Y[side][1] - tol
    assert lo[2] == pytest.approx(SOLE_Z_BOTTOM, abs=1e-4)
    assert model.geom_friction[gid, 0] == pytest.approx(1.0)


def test_stand_keyframe_feet_touch_floor(model: mujoco.MjModel) -> None:
    key = model.key("stand")
    np.testing.assert_allclose(key.qpos[7:], c.DEFAULT_JOINT_POS)
    np.testing.assert_allclose(key.ctrl, c.DEFAULT_JOINT_POS)
    np.testing.assert_allclose(key.qpos[3:7], [1, 0, 0, 0])
    assert key.qpos[2] == pytest.approx(c.DEFAULT_ROOT_HEIGHT, abs=1e-6)
    assert 0.74 < c.DEFAULT_ROOT_HEIGHT < 0.78
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, key.id)
    mujoco.mj_kinematics(model, d)
    feet = {model.body(b).id for b in c.FEET_BODIES}
    foot_z, other_z = [], []
    for gid in _collision_geoms(model):
        (foot_z if model.geom_bodyid[gid] in feet else other_z).append(_lowest_z(model, d, gid))
    assert abs(min(foot_z)) < 0.01
    assert min(other_z) > 0.03  # only the soles touch the ground


def test_collision_bits() -> None:
    """Robot touches the floor and objects with default contype/conaffinity, not itself."""
    spec = mujoco.MjSpec.from_file(str(c.MJCF_PATH))
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
    box = spec.worldbody.add_body(name="object", pos=[0.3, 0.0, 0.8])  # defaults: 1 / 1
    box.add_freejoint()
    box.add_geom(name="object_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1])
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("stand").id)
    d.qpos[2] -= 0.005  # press the soles 5 mm into the floor
    obj = m.jnt_qposadr[m.joint(m.body("object").jntadr[0]).id]
    mujoco.mj_kinematics(m, d)
    palm = d.site_xpos[m.site("left_palm").id].copy()
    d.qpos[obj : obj + 3] = palm + np.array([0.0, 0.0, -0.11])  # box top 1 cm into the left hand
    mujoco.mj_forward(m, d)
    floor, obj_geom = m.geom("floor").id, m.geom("object_geom").id
    pairs = {tuple(sorted((int(con.geom1), int(con.geom2)))) for con in d.contact[: d.ncon]}
    robot = set(_collision_geoms(m))
    for side in ("left", "right"):
        foot = m.geom(f"{side}_foot_collision").id
        assert tuple(sorted((floor, foot))) in pairs
    assert any(obj_geom in p and (set(p) & robot) for p in pairs)
    # Thigh and pelvis capsules overlap at rest, yet never collide.
    assert not any(set(p) <= robot for p in pairs)


def _simulate_stand(duration: float) -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = _scene()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("stand").id)
    d.ctrl[:] = c.DEFAULT_JOINT_POS
    for _ in range(round(duration / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    return m, d


def _assert_standing(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    pelvis = m.body("pelvis").id
    projected_gravity = d.xmat[pelvis].reshape(3, 3).T @ np.array([0.0, 0.0, -1.0])
    assert d.xpos[pelvis, 2] > 0.65
    assert projected_gravity[2] < -0.9
    floor = m.geom("floor").id
    touching = {int(con.geom1 + con.geom2 - floor) for con in d.contact[: d.ncon]
                if floor in (con.geom1, con.geom2)}
    for side in ("left", "right"):
        assert m.geom(f"{side}_foot_collision").id in touching
        assert d.site_xpos[m.site(f"{side}_foot").id, 2] < 0.01


def test_stands_under_pd_short() -> None:
    m, d = _simulate_stand(0.75)
    _assert_standing(m, d)


@pytest.mark.xfail(
    strict=True,
    reason=(
        "Pure PD at these gains cannot hold the stand pose: ankle-pitch stiffness 2*28.5 "
        "Nm/rad vs M*g*h ~ 207 Nm/rad (CoM 3.2 cm ahead of the ankles, 0.63 m up); the "
        "inverted-pendulum mode grows at ~3.2/s and the robot tips forward at ~1.12 s."
    ),
)
def test_stands_under_pd_2s() -> None:
    m, d = _simulate_stand(2.0)
    _assert_standing(m, d)
