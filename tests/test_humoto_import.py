"""HUMOTO import (contactmimic.retarget.humoto, tools/import_humoto.py) on a synthetic GLB.

The test builds its own sequence (tests/glb_builder.py): a Mixamo skeleton, Y-up,
centimetres, hips at 95 cm, under an ``Armature`` node that is yawed by 30 deg and offset;
the hips move 30 cm forward and yaw by 45 deg over 1 s, the left knee bends to 60 deg
(31 LINEAR keys), the right elbow flexes 90 deg at t = 0.5 s (STEP), plus a skinned body
mesh, a static floor mesh and an animated, scaled box (two primitives). Expected positions
are computed here with plain matrices, independently of the reader.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from glb_builder import GlbBuilder

from contactmimic.errors import ClipFormatError
from contactmimic.retarget import humoto
from contactmimic.utils.math import quat_to_matrix

REPO = Path(__file__).resolve().parents[1]
TOOL_PATH = REPO / "tools" / "import_humoto.py"
FPS = 30.0
DURATION = 1.0
ARMATURE_T = np.array([100.0, 0.0, 50.0])  # cm
ARMATURE_YAW = math.radians(30.0)
HIPS_T0 = np.array([0.0, 95.0, 0.0])
HIPS_FORWARD = 30.0  # cm along the armature's +Z over the clip
HIPS_YAW = math.radians(45.0)
KNEE_BEND = math.radians(60.0)
ELBOW_STEP_T, ELBOW_BEND = 0.5, math.radians(90.0)
BOX_HALF = np.array([10.0, 15.0, 10.0])  # mesh units; node scale (2, 1, 1)
BOX_SCALE = np.array([2.0, 1.0, 1.0])
BOX_T0, BOX_T1 = np.array([50.0, 40.0, 60.0]), np.array([50.0, 80.0, 60.0])
BOX_YAW = math.radians(90.0)

# name -> (parent, rest translation in cm); the character faces +Z, its left is +X.
SKELETON: dict[str, tuple[str | None, tuple[float, float, float]]] = {
    "Hips": (None, (0.0, 0.0, 0.0)),  # translation animated
    "Spine": ("Hips", (0.0, 10.0, 0.0)),
    "Spine1": ("Spine", (0.0, 10.0, 0.0)),
    "Spine2": ("Spine1", (0.0, 10.0, 0.0)),
    "Neck": ("Spine2", (0.0, 15.0, 0.0)),
    "Head": ("Neck", (0.0, 10.0, 0.0)),
    **{
        f"{side}{joint}": (parent if parent == "Spine2" else f"{side}{parent}", (sx * x, y, z))
        for side, sx in (("Left", 1.0), ("Right", -1.0))
        for joint, parent, (x, y, z) in (
            ("Shoulder", "Spine2", (8.0, 12.0, 0.0)),
            ("Arm", "Shoulder", (10.0, 0.0, 0.0)),
            ("ForeArm", "Arm", (25.0, 0.0, 0.0)),
            ("Hand", "ForeArm", (25.0, 0.0, 0.0)),
        )
    },
    **{
        f"{side}{joint}": ("Hips" if parent == "Hips" else f"{side}{parent}", (sx * x, y, z))
        for side, sx in (("Left", 1.0), ("Right", -1.0))
        for joint, parent, (x, y, z) in (
            ("UpLeg", "Hips", (9.0, -5.0, 0.0)),
            ("Leg", "UpLeg", (0.0, -42.0, 0.0)),
            ("Foot", "Leg", (0.0, -40.0, 0.0)),
            ("ToeBase", "Foot", (0.0, -8.0, 12.0)),
        )
    },
}


# ----------------------------------------------------------------------------- analytic model
def rot(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def quat_xyzw(axis: str, angle: float) -> np.ndarray:
    v = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}[axis]
    return np.array([*(math.sin(angle / 2) * np.array(v)), math.cos(angle / 2)])


def hom(R: np.ndarray | None = None, t: np.ndarray | None = None) -> np.ndarray:
    M = np.eye(4)
    if R is not None:
        M[:3, :3] = R
    if t is not None:
        M[:3, 3] = t
    return M


def local_pose(joint: str, t: float) -> np.ndarray:
    """Local transform of a joint at time t (what the animation encodes)."""
    offset = np.array(SKELETON[joint][1])
    R = np.eye(3)
    if joint == "Hips":
        offset = HIPS_T0 + np.array([0.0, 0.0, HIPS_FORWARD * t / DURATION])
        R = rot("y", HIPS_YAW * t / DURATION)
    elif joint == "LeftLeg":
        R = rot("x", KNEE_BEND * t / DURATION)
    elif joint == "RightForeArm" and t >= ELBOW_STEP_T:
        R = rot("y", ELBOW_BEND)
    return hom(R, offset)


def analytic_global(joint: str, t: float) -> np.ndarray:
    chain = []
    j: str | None = joint
    while j is not None:
        chain.append(local_pose(j, t))
        j = SKELETON[j][0]
    M = hom(rot("y", ARMATURE_YAW), ARMATURE_T)
    for L in reversed(chain):
        M = M @ L
    return M


def analytic_box(t: float) -> np.ndarray:
    a = t / DURATION
    M = hom(rot("y", BOX_YAW * a), BOX_T0 + a * (BOX_T1 - BOX_T0))
    M[:3, :3] = M[:3, :3] * BOX_SCALE
    return M


def to_zup_m(p_cm: np.ndarray) -> np.ndarray:
    """The documented convention: (x, y, z)_zup = 0.01 * (z, x, y)_gltf."""
    p = np.asarray(p_cm)
    return 0.01 * np.stack((p[..., 2], p[..., 0], p[..., 1]), axis=-1)


def box_corners(half: np.ndarray) -> np.ndarray:
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half


BOX_FACES = np.array(
    [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
     [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
)  # fmt: skip


# ----------------------------------------------------------------------------- GLB
def build_sequence(prefix: str = "mixamorig:", split: bool = False) -> bytes:
    """The test sequence; ``split`` writes the box in its own animation (as exporters that
    write one animation per object do) and adds a second, ignored take of the hips."""
    b = GlbBuilder()
    arm = b.node("Armature", translation=ARMATURE_T, rotation=quat_xyzw("y", ARMATURE_YAW))
    ids: dict[str, int] = {}
    for joint, (parent, offset) in SKELETON.items():
        ids[joint] = b.node(
            prefix + joint, parent=arm if parent is None else ids[parent], translation=offset
        )
    ibm = np.tile(hom(t=np.array([1.0, 2.0, 3.0])), (len(SKELETON), 1, 1))
    skin = b.skin([ids[j] for j in SKELETON], ibm)
    body_mesh = b.mesh("BodyMesh", [(box_corners(np.array([20.0, 80.0, 10.0])), BOX_FACES)])
    b.node("Body", parent=arm, mesh=body_mesh, skin=skin)
    floor = b.mesh("FloorMesh", [(box_corners(np.array([200.0, 1.0, 200.0])), BOX_FACES)])
    b.node("Floor", translation=(0.0, -1.0, 0.0), mesh=floor)
    box_mesh = b.mesh(
        "BoxMesh", [(box_corners(BOX_HALF), BOX_FACES), (box_corners(BOX_HALF / 5), BOX_FACES)]
    )
    box = b.node("Box", translation=BOX_T0, scale=BOX_SCALE, mesh=box_mesh)

    keys = np.arange(31) / 30.0
    q_yaw_end = -quat_xyzw("y", HIPS_YAW)  # same rotation, opposite sign: slerp must flip
    human = [
        (ids["Hips"], "translation", np.array([0.0, 1.0]),
         np.stack((HIPS_T0, HIPS_T0 + np.array([0.0, 0.0, HIPS_FORWARD]))), "LINEAR"),
        (ids["Hips"], "rotation", np.array([0.0, 1.0]),
         np.stack((quat_xyzw("y", 0.0), q_yaw_end)), "LINEAR"),
        (ids["LeftLeg"], "rotation", keys,
         np.stack([quat_xyzw("x", KNEE_BEND * k) for k in keys]), "LINEAR"),
        (ids["RightForeArm"], "rotation", np.array([0.0, ELBOW_STEP_T]),
         np.stack((quat_xyzw("y", 0.0), quat_xyzw("y", ELBOW_BEND))), "STEP"),
    ]  # fmt: skip
    objects = [
        (box, "translation", np.array([0.0, 1.0]), np.stack((BOX_T0, BOX_T1)), "LINEAR"),
        (box, "rotation", np.array([0.0, 1.0]),
         np.stack((quat_xyzw("y", 0.0), quat_xyzw("y", BOX_YAW))), "LINEAR"),
    ]  # fmt: skip
    if split:
        b.animation(human)
        b.animation(objects, name="BoxAction")
        b.animation([(ids["Hips"], "translation", np.array([0.0, 2.0]), np.zeros((2, 3)),
                      "LINEAR")], name="Take 002")  # fmt: skip
    else:
        b.animation(human + objects)
    return b.to_bytes()


@pytest.fixture(scope="module")
def glb_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("humoto") / "seq_box.glb"
    path.write_bytes(build_sequence())
    return path


@pytest.fixture(scope="module")
def gltf(glb_path: Path) -> humoto.Gltf:
    return humoto.read_glb(glb_path)


def load_tool():
    spec = importlib.util.spec_from_file_location("import_humoto", TOOL_PATH)
    assert spec is not None and spec.loader is not None
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


def ik_available() -> bool:
    return importlib.util.find_spec("contactmimic.retarget.ik") is not None


# ----------------------------------------------------------------------------- reader
def test_reader_parses_structure(gltf: humoto.Gltf) -> None:
    assert len(gltf.nodes) == 1 + len(SKELETON) + 3
    assert gltf.node_names[1] == "mixamorig:Hips"
    hips = gltf.node_names.index("mixamorig:Hips")
    assert gltf.parents[hips] == gltf.node_names.index("Armature")
    assert len(gltf.skins) == 1 and len(gltf.skins[0].joints) == len(SKELETON)
    ibm = gltf.skins[0].inverse_bind_matrices
    assert ibm.shape == (len(SKELETON), 4, 4)
    np.testing.assert_allclose(ibm[:, :3, 3], np.tile([1.0, 2.0, 3.0], (len(SKELETON), 1)))
    anim = gltf.animations[0]
    assert anim.name == "Take 001" and len(anim.channels) == 6
    assert {c.interpolation for c in anim.channels} == {"LINEAR", "STEP"}
    assert anim.start == 0.0 and anim.end == pytest.approx(1.0)
    assert anim.keyframe_fps() == pytest.approx(30.0, rel=1e-4)
    box = gltf.meshes[gltf.nodes[gltf.node_index("Box")].mesh]
    assert [p.faces.shape for p in box.primitives] == [(12, 3), (12, 3)]
    assert humoto.object_nodes(gltf) == [gltf.node_index("Box")]  # no body, floor, joints
    assert humoto.object_nodes(gltf, include_static=True) == [
        gltf.node_index("Floor"),
        gltf.node_index("Box"),
    ]


@pytest.mark.parametrize("fps", [30.0, 50.0])
def test_sampled_globals_match_analytic(gltf: humoto.Gltf, fps: float) -> None:
    globals_ = humoto.sample_animation(gltf, fps)
    times = humoto.sample_times(gltf, fps)
    assert len(times) == int(fps) + 1
    for joint in SKELETON:
        G = globals_["mixamorig:" + joint]
        expected = np.stack([analytic_global(joint, float(t)) for t in times])
        np.testing.assert_allclose(G, expected, atol=1e-3, err_msg=joint)  # cm, float32 file
        np.testing.assert_allclose(to_zup_m(G[:, :3, 3]), to_zup_m(expected[:, :3, 3]), atol=1e-4)
    box = np.stack([analytic_box(float(t)) for t in times])
    np.testing.assert_allclose(globals_["Box"], box, atol=1e-3)


def test_keypoints_zup_metres(gltf: humoto.Gltf) -> None:
    kp = humoto.mixamo_keypoints(gltf, FPS)
    assert kp.names == tuple(humoto.KEYPOINT_JOINTS)
    assert kp.joints[kp.index("torso")] == "mixamorig:Spine2"
    assert kp.joints[kp.index("left_wrist")] == "mixamorig:LeftHand"
    assert kp.positions.shape == (31, 17, 3) and kp.fps == FPS and kp.unit == "cm"
    for name in kp.names:
        joint = humoto.KEYPOINT_JOINTS[name][0]
        expected = to_zup_m(np.stack([analytic_global(joint, k / FPS)[:3, 3] for k in range(31)]))
        np.testing.assert_allclose(kp.positions[:, kp.index(name)], expected, atol=1e-4)
    z = kp.positions[..., 2]
    np.testing.assert_allclose(z[:, kp.index("pelvis")], 0.95, atol=1e-5)  # Y-up cm -> Z-up m
    np.testing.assert_allclose(z[:, kp.index("right_toe")], 0.0, atol=1e-5)
    assert abs(z[0, kp.index("left_toe")]) < 1e-5
    np.testing.assert_allclose(z[:, kp.index("right_ankle")], 0.08, atol=1e-5)
    np.testing.assert_allclose(z[0, kp.index("head")], 1.5, atol=1e-5)
    # glTF +Z (character forward) -> +X, glTF +X (character left) -> +Y, right-handed.
    heading = np.array([math.cos(ARMATURE_YAW), math.sin(ARMATURE_YAW), 0.0])
    step = kp.positions[-1, kp.index("pelvis")] - kp.positions[0, kp.index("pelvis")]
    np.testing.assert_allclose(step, 0.01 * HIPS_FORWARD * heading, atol=1e-5)
    left = kp.positions[0, kp.index("left_hip")] - kp.positions[0, kp.index("right_hip")]
    left /= np.linalg.norm(left)
    np.testing.assert_allclose(np.cross(heading, left), [0.0, 0.0, 1.0], atol=1e-5)
    assert kp.leg_length() == pytest.approx(0.82, abs=1e-4)


def test_axis_convention_is_a_rotation() -> None:
    A = humoto.YUP_TO_ZUP
    assert np.linalg.det(A) == pytest.approx(1.0)
    np.testing.assert_allclose(A @ A.T, np.eye(3))
    np.testing.assert_allclose(humoto.to_zup_points([0, 0, 100.0]), [1.0, 0, 0])  # forward
    np.testing.assert_allclose(humoto.to_zup_points([100.0, 0, 0]), [0, 1.0, 0])  # left
    np.testing.assert_allclose(humoto.to_zup_points([0, 100.0, 0]), [0, 0, 1.0])  # up
    np.testing.assert_allclose(humoto.to_zup_points([0, 1.0, 0], "m"), [0, 0, 1.0])


def test_units_checked_and_detected(gltf: humoto.Gltf) -> None:
    with pytest.raises(ClipFormatError, match="pass --unit cm") as err:
        humoto.mixamo_keypoints(gltf, FPS, unit="m")
    assert "\n" not in str(err.value)
    kp = humoto.mixamo_keypoints(gltf, FPS, unit="auto")
    assert kp.unit == "cm" and kp.positions[0, 0, 2] == pytest.approx(0.95, abs=1e-5)


def test_scale_to_robot(gltf: humoto.Gltf) -> None:
    kp = humoto.mixamo_keypoints(gltf, FPS)
    scaled = humoto.mixamo_keypoints(gltf, FPS, scale_to_robot=humoto.G1_LEG_LENGTH_M)
    s = humoto.G1_LEG_LENGTH_M / 0.82
    assert scaled.scale == pytest.approx(s, rel=1e-5)
    assert scaled.leg_length() == pytest.approx(humoto.G1_LEG_LENGTH_M, rel=1e-5)
    centre = kp.positions[0, 0] * [1.0, 1.0, 0.0]
    np.testing.assert_allclose(scaled.scale_centre, centre, atol=1e-9)
    np.testing.assert_allclose(scaled.positions, centre + s * (kp.positions - centre), atol=1e-9)
    np.testing.assert_allclose(scaled.positions[:, 0, 2], 0.95 * s, atol=1e-5)
    np.testing.assert_allclose(scaled.positions[:, kp.index("right_toe"), 2], 0.0, atol=1e-5)


def test_g1_leg_length_constant() -> None:
    import mujoco

    from contactmimic.robots.g1 import constants as g1

    m = mujoco.MjModel.from_xml_path(str(g1.MJCF_PATH))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    hip, knee, ankle = (
        d.xpos[m.body(f"left_{b}_link").id] for b in ("hip_roll", "knee", "ankle_pitch")
    )
    length = np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee)
    assert length == pytest.approx(humoto.G1_LEG_LENGTH_M, abs=2e-3)


def test_quaternion_helpers_and_matrix_nodes(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    R = humoto.quat_xyzw_to_matrix(q)
    wxyz = humoto.matrix_to_quat_wxyz(R)
    expected = q[:, [3, 0, 1, 2]] * np.sign(q[:, 3:4])
    np.testing.assert_allclose(wxyz, expected, atol=1e-9)
    mid = humoto.slerp(q[:1], q[1:2], np.array([0.5]))
    angle = 2 * np.arccos(np.clip(abs(np.sum(q[0] * q[1])), 0, 1))
    assert 2 * np.arccos(np.clip(abs(np.sum(mid[0] * q[0])), 0, 1)) == pytest.approx(angle / 2)
    # A node given by a (column-major) matrix, child of a TRS node.
    M = hom(rot("x", 0.3) @ rot("y", -1.1) * 2.0, np.array([1.0, -2.0, 3.0]))
    b = GlbBuilder()
    parent = b.node("parent", translation=(0.0, 5.0, 0.0))
    b.node("child", parent=parent)
    b.doc["nodes"][1]["matrix"] = M.T.reshape(-1).tolist()
    path = tmp_path / "matrix.glb"
    path.write_bytes(b.to_bytes())
    g = humoto.read_glb(path)
    np.testing.assert_allclose(g.rest_globals()[1], hom(t=np.array([0, 5.0, 0])) @ M, atol=1e-12)
    node = g.nodes[1]
    np.testing.assert_allclose(humoto.trs_matrix(node.translation, node.rotation, node.scale), M,
                               atol=1e-12)  # fmt: skip


@pytest.mark.parametrize(
    ("name", "canonical"),
    [
        ("mixamorig:Hips", "Hips"),
        ("mixamorig1:LeftHand", "LeftHand"),
        ("mixamorig12:RightToeBase", "RightToeBase"),
        ("Armature|mixamorig:Head", "Head"),
        ("mixamorig_Spine2", "Spine2"),
        ("Hips", "Hips"),
        ("mixamorig:Hips#7", "Hips"),
    ],
)
def test_canonical_joint_name(name: str, canonical: str) -> None:
    assert humoto.canonical_joint_name(name) == canonical


def test_other_namespace_prefix(tmp_path: Path, gltf: humoto.Gltf) -> None:
    path = tmp_path / "prefixed.glb"
    path.write_bytes(build_sequence("mixamorig1:"))
    kp = humoto.mixamo_keypoints(humoto.read_glb(path), FPS)
    assert kp.joints[0] == "mixamorig1:Hips"
    np.testing.assert_allclose(kp.positions, humoto.mixamo_keypoints(gltf, FPS).positions)


def test_missing_joint_is_one_line(tmp_path: Path) -> None:
    b = GlbBuilder()
    hips = b.node("mixamorig:Hips", translation=(0, 95, 0))
    b.animation([(hips, "translation", np.array([0.0, 1.0]), np.zeros((2, 3)), "LINEAR")])
    path = tmp_path / "nolegs.glb"
    path.write_bytes(b.to_bytes())
    with pytest.raises(ClipFormatError, match="lacks the Mixamo joint") as err:
        humoto.mixamo_keypoints(humoto.read_glb(path), FPS)
    assert "\n" not in str(err.value) and "nolegs.glb" in str(err.value)


def test_animations_per_object_are_merged(tmp_path: Path, gltf: humoto.Gltf) -> None:
    path = tmp_path / "split.glb"
    path.write_bytes(build_sequence(split=True))
    split = humoto.read_glb(path)
    assert [a.name for a in split.animations] == ["Take 001", "BoxAction", "Take 002"]
    assert humoto.get_animation(split).name == "Take 001+BoxAction"
    np.testing.assert_allclose(
        humoto.mixamo_keypoints(split, FPS).positions,
        humoto.mixamo_keypoints(gltf, FPS).positions,
    )
    np.testing.assert_allclose(
        humoto.object_tracks(split, FPS)["Box"], humoto.object_tracks(gltf, FPS)["Box"]
    )
    take2 = humoto.sample_animation(split, FPS, animation="Take 002")
    assert len(take2["Box"]) == 61  # 2 s take
    np.testing.assert_allclose(take2["Box"][:, :3, 3], np.tile(BOX_T0, (61, 1)))  # not animated
    with pytest.raises(ClipFormatError, match="no animation 'Take 3'"):
        humoto.get_animation(split, "Take 3")


# ----------------------------------------------------------------------------- objects
def test_object_track_and_mesh(gltf: humoto.Gltf) -> None:
    tracks = humoto.object_tracks(gltf, FPS)
    assert list(tracks) == ["Box"]
    pose = tracks["Box"]
    assert pose.shape == (31, 7)
    a = np.arange(31) / 30.0
    np.testing.assert_allclose(
        pose[:, :3], to_zup_m(BOX_T0 + a[:, None] * (BOX_T1 - BOX_T0)), atol=1e-6
    )
    # A yaw about glTF +Y is a yaw about +Z in the robot frame: wxyz (cos, 0, 0, sin).
    half = BOX_YAW * a / 2
    expected_q = np.stack((np.cos(half), 0 * a, 0 * a, np.sin(half)), axis=1)
    np.testing.assert_allclose(pose[:, 3:], expected_q, atol=1e-6)

    mesh = humoto.object_mesh(gltf, "Box")
    assert len(mesh.faces) == 24 and mesh.metadata["face_primitive"].tolist() == [0] * 12 + [1] * 12
    # Extents (20, 15, 10) cm in glTF x, y, z after the node scale -> (0.10, 0.20, 0.15) m.
    np.testing.assert_allclose(mesh.bounds, [[-0.10, -0.20, -0.15], [0.10, 0.20, 0.15]], atol=1e-6)
    # Pose applied to the mesh = the analytic world vertices.
    R = quat_to_matrix(torch.tensor(pose[:, 3:])).numpy()
    world = np.einsum("tij,vj->tvi", R, mesh.vertices) + pose[:, None, :3]
    local = np.concatenate((box_corners(BOX_HALF), box_corners(BOX_HALF / 5)))
    G = np.stack([analytic_box(float(t)) for t in a])
    expected = to_zup_m(np.einsum("tij,vj->tvi", G[:, :3, :3], local) + G[:, None, :3, 3])
    np.testing.assert_allclose(world, expected, atol=1e-5)


def test_part_map(tmp_path: Path, gltf: humoto.Gltf) -> None:
    mesh = humoto.object_mesh(gltf, "Box")
    default = humoto.part_faces(mesh)
    assert list(default) == ["surface"] and default["surface"].tolist() == list(range(24))
    path = tmp_path / "parts.json"
    path.write_text(
        json.dumps({"_comment": "x", "Box": {"shell": [0], "core": [[12, 20], [20, 24]]}})
    )
    pm = humoto.load_part_map(path)
    assert pm == {"Box": {"shell": [0], "core": [(12, 20), (20, 24)]}}
    faces = humoto.part_faces(mesh, pm["Box"])
    assert faces["shell"].tolist() == list(range(12))
    assert faces["core"].tolist() == [*range(12, 24)]
    assert humoto.part_faces(mesh, {"core": [1]})["core"].tolist() == [*range(12, 24)]
    with pytest.raises(ClipFormatError, match="share faces"):
        humoto.part_faces(mesh, {"a": [0], "b": [(5, 6)]})
    with pytest.raises(ClipFormatError, match="exceeds"):
        humoto.part_faces(mesh, {"a": [(0, 99)]})
    with pytest.raises(ClipFormatError, match="primitive 4"):
        humoto.part_faces(mesh, {"a": [4]})
    path.write_text(json.dumps({"Box": {"shell": ["top"]}}))
    with pytest.raises(ClipFormatError, match="neither a primitive index") as err:
        humoto.load_part_map(path)
    assert "\n" not in str(err.value)


# ----------------------------------------------------------------------------- malformed
def _expect_one_line(path: Path, match: str) -> None:
    with pytest.raises(ClipFormatError, match=match) as err:
        humoto.read_glb(path)
    msg = str(err.value)
    assert "\n" not in msg and path.name in msg, msg


def test_malformed_files(tmp_path: Path) -> None:
    good = build_sequence()
    bad = tmp_path / "x.glb"
    bad.write_bytes(b"PK\x03\x04" + good[4:])
    _expect_one_line(bad, r"is not a GLB \(bad magic .*pass a HUMOTO sequence \.glb")
    short = tmp_path / "short.glb"
    short.write_bytes(good[:7])
    _expect_one_line(short, "shorter than the 12-byte header")
    cut = tmp_path / "cut.glb"
    cut.write_bytes(good[: len(good) - 100])
    _expect_one_line(cut, "truncated")
    v1 = tmp_path / "v1.glb"
    v1.write_bytes(good[:4] + (1).to_bytes(4, "little") + good[8:])
    _expect_one_line(v1, "version 1")
    garbage = tmp_path / "garbage.glb"
    js = b"{not json"
    js += b" " * (-len(js) % 4)
    body = len(js).to_bytes(4, "little") + (0x4E4F534A).to_bytes(4, "little") + js
    garbage.write_bytes(
        b"glTF" + (2).to_bytes(4, "little") + (12 + len(body)).to_bytes(4, "little") + body
    )
    _expect_one_line(garbage, "JSON is not valid")
    # An accessor that claims more elements than its buffer view holds.
    b = GlbBuilder()
    b.node("n", mesh=b.mesh("m", [(box_corners(np.ones(3)), BOX_FACES)]))
    b.doc["accessors"][0]["count"] = 1000
    over = tmp_path / "over.glb"
    over.write_bytes(b.to_bytes())
    _expect_one_line(over, "bufferView 0 is too short")
    _expect_one_line(tmp_path / "missing.glb", "does not exist")
    b = GlbBuilder()
    b.node("n")
    b.doc["nodes"][0]["children"] = ["x"]
    odd = tmp_path / "odd.glb"
    odd.write_bytes(b.to_bytes())
    _expect_one_line(odd, "malformed glTF content")


def test_no_animation_is_one_line(tmp_path: Path) -> None:
    b = GlbBuilder()
    b.node("mixamorig:Hips")
    path = tmp_path / "static.glb"
    path.write_bytes(b.to_bytes())
    with pytest.raises(ClipFormatError, match="has no animation") as err:
        humoto.sample_animation(humoto.read_glb(path))
    assert "\n" not in str(err.value)


# ----------------------------------------------------------------------------- resampling
def test_resample_30_to_50_keeps_shared_times(gltf: humoto.Gltf) -> None:
    kp = humoto.mixamo_keypoints(gltf, FPS)
    kp50 = kp.resampled(50.0)
    assert kp50.fps == 50.0 and kp50.positions.shape == (51, 17, 3)
    np.testing.assert_allclose(kp50.positions[::5], kp.positions[::3], atol=1e-12)
    # Between keys: linear in position (the pelvis moves linearly, so it is exact there).
    direct = humoto.mixamo_keypoints(gltf, 50.0)
    np.testing.assert_allclose(kp50.positions[:, 0], direct.positions[:, 0], atol=1e-6)
    smooth = [i for i, n in enumerate(kp.names) if n != "right_wrist"]  # STEP elbow: a jump
    np.testing.assert_allclose(kp50.positions[:, smooth], direct.positions[:, smooth], atol=5e-3)

    pose = humoto.object_tracks(gltf, FPS)["Box"]
    pose50 = humoto.resample_poses(pose, FPS, 50.0)
    assert pose50.shape == (51, 7)
    np.testing.assert_allclose(pose50[::5], pose[::3], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(pose50[:, 3:], axis=1), 1.0, atol=1e-12)
    # Constant-rate yaw: slerp between frames reproduces the analytic rotation exactly.
    np.testing.assert_allclose(pose50, humoto.object_tracks(gltf, 50.0)["Box"], atol=1e-6)
    assert humoto.resample_count(31, 30.0, 50.0) == 51
    assert humoto.resample_count(30, 30.0, 50.0) == 49  # last frame at 0.9667 s -> 0.96 s


# ----------------------------------------------------------------------------- tool
def test_tool_keypoints_only(tmp_path: Path, glb_path: Path) -> None:
    tool = load_tool()
    out = tmp_path / "kp.npz"
    assert tool.main([str(glb_path), "--keypoints-only", str(out), "--no-scale"]) == 0
    with np.load(out, allow_pickle=False) as npz:
        assert float(npz["fps"]) == 50.0
        assert tuple(npz["names"]) == tuple(humoto.KEYPOINT_JOINTS)
        assert npz["positions"].shape == (51, 17, 3)
        assert npz["object_names"].tolist() == ["Box"] and npz["object_pose"].shape == (1, 51, 7)
        np.testing.assert_allclose(
            npz["positions"][0, 0], to_zup_m(analytic_global("Hips", 0)[:3, 3]), atol=1e-5
        )
        meta = json.loads(str(npz["metadata"]))
    assert meta["source"] == "HUMOTO:seq_box.glb" and meta["unit"] == "cm"
    assert meta["fps_in"] == 30.0 and meta["object"] == "Box"


def test_tool_errors_are_one_line(
    tmp_path: Path, glb_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tool = load_tool()
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"not a glb at all")
    assert tool.main([str(bad), "--keypoints-only", str(tmp_path / "o.npz")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: file bad.glb is not a GLB") and err.count("\n") == 1
    assert (
        tool.main([str(glb_path), "--keypoints-only", str(tmp_path / "o.npz"), "--object", "Chair"])
        == 1
    )
    assert "no animated object node 'Chair'" in capsys.readouterr().err
    assert (
        tool.main([str(glb_path), "--keypoints-only", str(tmp_path / "o.npz"), "--unit", "m"]) == 1
    )
    err = capsys.readouterr().err
    assert err.startswith("error: file seq_box.glb: the human leg is 82 m long")
    assert "pass --unit cm" in err and err.count("\n") == 1
    assert tool.main([str(glb_path), "--out", str(tmp_path / "c.npz"), "--max-frames", "1"]) == 2


@pytest.mark.skipif(not ik_available(), reason="contactmimic.retarget.ik is not present")
def test_tool_retargets_to_a_valid_clip(tmp_path: Path, glb_path: Path) -> None:
    from contactmimic.motion.clip import load_clip
    from contactmimic.robots.g1 import constants as g1

    tool = load_tool()
    parts = tmp_path / "parts.json"
    parts.write_text(json.dumps({"Box": {"shell": [0], "core": [1]}}))
    out = tmp_path / "clip.npz"
    argv = [str(glb_path), "--out", str(out), "--part-map", str(parts), "--max-frames", "4",
            "--body-only"]
    assert tool.main(argv) == 0
    clip = load_clip(out, expected_joint_names=g1.JOINT_NAMES)
    assert clip.num_frames == 4 and clip.fps == 50.0
    assert clip.object_name == "Box" and clip.object_part_names == ("shell", "core")
    assert clip.metadata["source"] == "HUMOTO:seq_box.glb"
    assert clip.metadata["variant"] == "original" and clip.metadata["inflation_m"] == 0.0
    assert clip.metadata["humoto"]["scale_to_robot"] == pytest.approx(
        humoto.G1_LEG_LENGTH_M / 0.82, rel=1e-5
    )
    # The robot's pelvis follows the scaled human pelvis horizontally (its height differs:
    # the G1 pelvis origin sits higher above the hip joints than Mixamo's Hips).
    kp = humoto.mixamo_keypoints(
        humoto.read_glb(glb_path), FPS, scale_to_robot=humoto.G1_LEG_LENGTH_M
    ).resampled(50.0)
    np.testing.assert_allclose(clip.root_pos[:, :2], kp.positions[:4, 0, :2], atol=0.02)
    np.testing.assert_allclose(
        clip.object_pose[:, :3],
        kp.scale_centre
        + kp.scale
        * (humoto.object_tracks(humoto.read_glb(glb_path), 50.0)["Box"][:4, :3] - kp.scale_centre),
        atol=1e-5,
    )


def test_a_mirror_symmetric_sequence_retargets_symmetrically(tmp_path: Path) -> None:
    """Both arms lowered together onto mirrored stands: the retargeted robot is its own
    mirror image (left and right joints mirrored, no waist roll or yaw, root on the
    sagittal plane), so neither wrist gets more contact label than the other. With a uniform
    posture pull the first frame fell into a twisted torso (waist roll at its limit)."""
    from glb_builder import mirrored_reach_sequence

    from contactmimic.retarget.ik import retarget
    from contactmimic.retarget.ik_config import RetargetCfg
    from contactmimic.robots.g1 import constants as g1
    from contactmimic.robots.g1 import robot_cfg
    from contactmimic.sim.scene import SceneCfg, compile_scene

    glb = tmp_path / "mirror.glb"
    glb.write_bytes(mirrored_reach_sequence())
    kp = humoto.mixamo_keypoints(humoto.read_glb(glb), FPS,
                                 scale_to_robot=humoto.G1_LEG_LENGTH_M).resampled(50.0)
    names = [n for n in kp.names if n in RetargetCfg().keypoint_frames]
    res = retarget(kp.to_track(names=names, frames=3), compile_scene(SceneCfg(robot=robot_cfg())),
                   RetargetCfg())
    q = res.qpos[:, 7:]
    joints = list(g1.JOINT_NAMES)
    for name in joints:
        if not name.startswith("left_"):
            continue
        mirrored = 1.0 if any(k in name for k in ("pitch", "knee", "elbow")) else -1.0
        left, right = q[:, joints.index(name)], q[:, joints.index(name.replace("left_", "right_"))]
        np.testing.assert_allclose(left, mirrored * right, atol=2e-3, err_msg=name)
    for name in ("waist_roll_joint", "waist_yaw_joint"):
        assert np.abs(q[:, joints.index(name)]).max() < 2e-3, name
    assert np.abs(res.qpos[:, 1]).max() < 1e-3  # root on the sagittal plane
