"""The object library on C MuJoCo: scene compilation with the G1, naming, mass, inflation,
analytic part distances against mj_geomDistance, and a free box resting on the floor."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from contactmimic.errors import ContactMimicError
from contactmimic.objects import (
    OBJECT_MAKERS,
    ObjectCfg,
    PrimitiveGeom,
    build_part_geometry,
    geom_name,
    geom_part_map,
    make_box,
    make_chair,
    make_table,
    make_whiteboard,
    object_body_id,
    object_editor,
    object_mocap_id,
    object_qpos_adr,
    part_geom_ids,
    part_surface_distance,
    quat_rotate_inverse,
)
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.scene import SceneCfg, compile_scene

PROBE_R = 1e-3  # radius of the probe sphere standing in for a point


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def random_quat(rng: np.random.Generator) -> tuple[float, float, float, float]:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def mixed_object(quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)) -> ObjectCfg:
    """All four primitive types, rotated inside the object frame, two of them in one part."""
    tilt = (math.cos(0.3), math.sin(0.3), 0.0, 0.0)
    return ObjectCfg(
        name="mixed",
        kind="test",
        parts={
            "rod": (
                PrimitiveGeom("capsule", (0.05, 0.2), pos=(0.0, 0.0, 0.5), quat=tilt),
                PrimitiveGeom("sphere", (0.1,), pos=(0.3, 0.0, 0.5)),
            ),
            "drum": (PrimitiveGeom("cylinder", (0.15, 0.1), pos=(0.0, 0.5, 0.4), quat=tilt),),
            "block": (PrimitiveGeom("box", (0.1, 0.2, 0.05), pos=(0.0, -0.5, 0.3), quat=tilt),),
        },
        pos=(0.2, -0.1, 0.0),
        quat=quat,
    )


def rotate(q: tuple[float, ...], v: np.ndarray) -> np.ndarray:
    """Rotate points v (n, 3) by quaternion q (w, x, y, z)."""
    conj = torch.tensor(q, dtype=torch.float64) * torch.tensor([1.0, -1.0, -1.0, -1.0])
    return quat_rotate_inverse(conj, torch.tensor(v, dtype=torch.float64)).numpy()


def sample_points(obj: ObjectCfg, rng: np.random.Generator, n_far: int, n_near: int) -> np.ndarray:
    """World points: n_far uniform around the object, n_near per geom inside or within 3 cm
    of its bounding box (so that inside, near and far points are all tested)."""
    pts = [np.array(obj.pos) + np.array([0, 0, 0.5]) + rng.uniform(-0.9, 0.9, size=(n_far, 3))]
    for geoms in obj.parts.values():
        for g in geoms:
            r, h, _ = g.padded_size
            ext = {"box": g.size, "capsule": (r, r, h + r), "cylinder": (r, r, h)}
            half = np.array(ext.get(g.type, (r, r, r))) + 0.03
            local = rotate(g.quat, rng.uniform(-1, 1, size=(n_near, 3)) * half) + np.array(g.pos)
            pts.append(rotate(obj.quat, local) + np.array(obj.pos))
    return np.concatenate(pts)


def probe_editor(spec: mujoco.MjSpec) -> None:
    """A non-colliding mocap sphere used as a point for mj_geomDistance."""
    body = spec.worldbody.add_body(name="probe", mocap=True, pos=[0, 0, 5])
    body.add_geom(
        name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PROBE_R, 0, 0],
        contype=0, conaffinity=0,
    )  # fmt: skip


@pytest.mark.parametrize("kind", sorted(OBJECT_MAKERS))
def test_each_object_compiles_with_the_g1(kind: str) -> None:
    obj = OBJECT_MAKERS[kind]()
    mjm = compile_scene(SceneCfg(robot=robot_cfg(), editors=(object_editor(obj),)))
    assert mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, "pelvis") >= 0
    bid = object_body_id(mjm, obj)
    assert mjm.body_parentid[bid] == 0
    if obj.fixed:
        assert object_mocap_id(mjm, obj) >= 0
        assert mjm.body_jntnum[bid] == 0
    else:
        adr = object_qpos_adr(mjm, obj)
        assert adr == mjm.nq - 7
        assert mjm.body_mass[bid] == pytest.approx(obj.mass, rel=1e-6)
    ids = part_geom_ids(mjm, obj)
    assert tuple(ids) == obj.part_names
    colours = set()
    for part, gids in ids.items():
        assert len(gids) == len(obj.parts[part])
        for i, gid in enumerate(gids):
            assert mjm.geom(gid).name == geom_name(obj, part, i) == f"{obj.name}/{part}/{i}"
            assert mjm.geom_bodyid[gid] == bid
            assert (mjm.geom_contype[gid], mjm.geom_conaffinity[gid]) == (1, 1)
            assert mjm.geom_group[gid] == 0
            assert mjm.geom_friction[gid][0] == pytest.approx(obj.friction)
        colours.add(tuple(mjm.geom_rgba[gids[0]]))
    assert len(colours) == len(ids)  # one colour per part
    gmap = geom_part_map(mjm, obj)
    assert sorted(set(gmap.values())) == sorted(obj.part_names)
    assert len(gmap) == sum(len(g) for g in obj.parts.values())


def test_library_parts_and_dimensions() -> None:
    chair = make_chair()
    assert chair.part_names == ("seat", "backrest", "legs")
    assert len(chair.parts["legs"]) == 4
    seat = chair.parts["seat"][0]
    assert seat.pos[2] + seat.size[2] == pytest.approx(0.45)  # seat top
    back = chair.parts["backrest"][0]
    assert back.pos[0] < 0.0  # backrest behind the seat centre (chair faces +x)
    assert back.pos[2] + back.size[2] == pytest.approx(0.90)
    for leg in chair.parts["legs"]:
        assert leg.pos[2] - leg.size[2] == pytest.approx(0.0)  # legs stand on the floor
    table = make_table()
    assert table.part_names == ("top", "legs")
    top = table.parts["top"][0]
    assert top.pos[2] + top.size[2] == pytest.approx(0.75)
    assert (2 * top.size[0], 2 * top.size[1]) == pytest.approx((1.2, 0.7))
    board = make_whiteboard()
    assert board.part_names == ("board", "frame")
    b = board.parts["board"][0]
    assert b.pos[0] - b.size[0] == pytest.approx(0.0)  # writing surface at x = 0, facing -x
    box = make_box()
    assert box.part_names == ("surface",)
    assert not box.fixed and box.mass == 2.0 and box.pos[2] == pytest.approx(0.15)


def test_all_objects_in_one_scene_and_unique_names() -> None:
    objs = (
        make_chair(pos=(1.0, 0.0, 0.0)),
        make_table(pos=(2.0, 1.0, 0.0), quat=yaw_quat(0.7)),
        make_whiteboard(pos=(0.0, 2.0, 0.0)),
        make_box(pos=(-1.0, 0.0, 0.15)),
    )
    mjm = compile_scene(SceneCfg(robot=robot_cfg(), editors=tuple(object_editor(o) for o in objs)))
    assert mjm.nmocap == 3
    with pytest.raises(ContactMimicError, match="unique name"):
        compile_scene(SceneCfg(robot=robot_cfg(),
                               editors=(object_editor(objs[0]), object_editor(objs[0]))))


def test_fixed_objects_are_static_and_free_box_rests_on_floor() -> None:
    chair = make_chair(pos=(-1.5, 0.0, 0.0))
    box = make_box(pos=(2.0, 0.0, 0.6), quat=yaw_quat(0.4))
    mjm = compile_scene(SceneCfg(robot=robot_cfg(),
                                 editors=(object_editor(chair), object_editor(box))))
    data = mujoco.MjData(mjm)
    adr = object_qpos_adr(mjm, box)
    chair_geoms = set(geom_part_map(mjm, chair))
    for _ in range(300):  # 1.5 s: lands after ~0.3 s, then settles
        mujoco.mj_step(mjm, data)
        for c in data.contact[: data.ncon]:
            assert not {c.geom1, c.geom2} <= chair_geoms | {0}  # no chair-floor contact
    assert data.qpos[adr + 2] == pytest.approx(0.15, abs=0.005)
    assert np.linalg.norm(data.qvel[mjm.nv - 6 : mjm.nv - 3]) < 0.05
    assert data.xpos[object_body_id(mjm, chair)] == pytest.approx((-1.5, 0.0, 0.0))


def test_inflated_part_grows_by_delta() -> None:
    chair = make_chair()
    fat = chair.inflated("seat", 0.05)
    assert fat.parts["legs"] == chair.parts["legs"]
    assert fat.parts["backrest"] == chair.parts["backrest"]
    s0, s1 = chair.parts["seat"][0], fat.parts["seat"][0]
    assert np.allclose(np.array(s1.size) - np.array(s0.size), 0.05)
    with pytest.raises(ContactMimicError, match="no part"):
        chair.inflated("armrest", 0.05)

    rng = np.random.default_rng(0)
    delta = 0.07
    # box: points in front of each face region are exactly delta closer; elsewhere >= delta
    board = make_whiteboard(quat=yaw_quat(0.3), pos=(0.5, 0.2, 0.0))
    thick = board.inflated("board", delta)
    b = board.parts["board"][0]
    pos = torch.tensor(board.pos, dtype=torch.float64)
    quat = torch.tensor(board.quat, dtype=torch.float64)
    local = rng.uniform(-1.0, 1.0, size=(500, 3)) * (np.array(b.size) + 0.3)
    pts_obj = torch.tensor(local + np.array(b.pos))
    conj = quat * torch.tensor([1.0, -1.0, -1.0, -1.0], dtype=torch.float64)
    pts = quat_rotate_inverse(conj, pts_obj) + pos  # object -> world
    d0 = part_surface_distance(pts, board, "board", pos, quat)
    d1 = part_surface_distance(pts, thick, "board", pos, quat)
    assert torch.all(d1 <= d0 - delta + 1e-9)
    face = (np.abs(local) > np.array(b.size)).sum(axis=1) <= 1  # face region or inside
    assert face.sum() > 50
    assert torch.allclose(d1[face], d0[face] - delta, atol=1e-9)
    # capsule (and sphere): the offset surface is exact everywhere
    obj = mixed_object(quat=random_quat(rng))
    fat_rod = obj.inflated("rod", delta)
    pos = torch.tensor(obj.pos, dtype=torch.float64)
    quat = torch.tensor(obj.quat, dtype=torch.float64)
    pts = pos + torch.tensor(rng.uniform(-0.8, 0.8, size=(500, 3)))
    geo0 = build_part_geometry(obj, ("rod",), dtype=torch.float64)
    geo1 = build_part_geometry(fat_rod, ("rod",), dtype=torch.float64)
    assert torch.allclose(
        geo1.geom_distance(pts, pos, quat), geo0.geom_distance(pts, pos, quat) - delta
    )
    # and MuJoCo sees the same clearance change at a point above the seat
    mjm0 = compile_scene(SceneCfg(robot=robot_cfg(), editors=(object_editor(chair), probe_editor)))
    mjm1 = compile_scene(SceneCfg(robot=robot_cfg(), editors=(object_editor(fat), probe_editor)))
    gaps = []
    for mjm in (mjm0, mjm1):
        data = mujoco.MjData(mjm)
        probe = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, "probe")
        data.mocap_pos[mjm.body_mocapid[mjm.geom_bodyid[probe]]] = (0.1, 0.0, 0.6)
        mujoco.mj_kinematics(mjm, data)
        gid = part_geom_ids(mjm, chair)["seat"][0]
        gaps.append(mujoco.mj_geomDistance(mjm, data, probe, gid, 10.0, None) + PROBE_R)
    assert gaps[0] == pytest.approx(0.15, abs=1e-6)
    assert gaps[1] == pytest.approx(0.10, abs=1e-6)


@pytest.mark.parametrize("kind", ["chair", "table", "whiteboard", "box", "mixed"])
def test_analytic_distance_matches_mj_geom_distance(kind: str) -> None:
    rng = np.random.default_rng(1)
    base = mixed_object() if kind == "mixed" else OBJECT_MAKERS[kind]()
    # a random yaw (fixed objects) or a random full rotation (free box, mixed) and offset
    quat = random_quat(rng) if kind in ("box", "mixed") else yaw_quat(float(rng.uniform(-3, 3)))
    obj = base.with_pose((0.3, -0.2, base.pos[2]), quat)
    mjm = compile_scene(SceneCfg(robot=robot_cfg(), editors=(object_editor(obj), probe_editor)))
    data = mujoco.MjData(mjm)
    probe = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_GEOM, "probe")
    probe_mocap = int(mjm.body_mocapid[mjm.geom_bodyid[probe]])
    ids = part_geom_ids(mjm, obj)
    geo = build_part_geometry(obj, dtype=torch.float64)
    pts = sample_points(obj, rng, n_far=30, n_near=8)
    n = len(pts)
    analytic = geo.distance(
        torch.tensor(pts),
        torch.tensor(obj.pos, dtype=torch.float64),
        torch.tensor(obj.quat, dtype=torch.float64),
    ).numpy()
    reference = np.zeros((n, len(ids)))
    for k in range(n):
        data.mocap_pos[probe_mocap] = pts[k]
        mujoco.mj_kinematics(mjm, data)
        for p, gids in enumerate(ids.values()):
            reference[k, p] = min(
                mujoco.mj_geomDistance(mjm, data, probe, g, 10.0, None) for g in gids
            )
    reference += PROBE_R
    assert (analytic < 0).sum() >= 4 and (np.abs(analytic) < 0.03).sum() >= 4  # inside, near
    assert np.abs(analytic - reference).max() < 1e-3, np.abs(analytic - reference).max()
    # the single-part function agrees with the stacked geometry
    part = obj.part_names[-1]
    single = part_surface_distance(
        torch.tensor(pts),
        obj,
        part,
        torch.tensor(obj.pos, dtype=torch.float64),
        torch.tensor(obj.quat, dtype=torch.float64),
    ).numpy()
    assert np.allclose(single, analytic[:, -1])


def test_distance_batches_and_broadcasts() -> None:
    obj = make_table()
    geo = build_part_geometry(obj)
    N, B = 5, 7
    pts = torch.randn(N, B, 3)
    pos = torch.randn(N, 1, 3) * 0.1
    quat = torch.nn.functional.normalize(torch.randn(N, 1, 4), dim=-1)
    d = geo.distance(pts, pos, quat)
    assert d.shape == (N, B, 2)
    for i in range(N):
        di = geo.distance(pts[i], pos[i, 0], quat[i, 0])
        assert torch.allclose(d[i], di, atol=1e-6)
    # signed: the centre of the top is inside it (negative), a point 10 cm above is +0.1
    top = torch.tensor([[0.0, 0.0, 0.73], [0.0, 0.0, 0.85]])
    dt = part_surface_distance(top, obj, "top", torch.zeros(3), torch.tensor([1.0, 0, 0, 0]))
    assert dt[0] == pytest.approx(-0.02, abs=1e-6) and dt[1] == pytest.approx(0.1, abs=1e-6)


def test_bad_configs_raise_clear_errors() -> None:
    with pytest.raises(ContactMimicError, match="unknown primitive"):
        PrimitiveGeom("mesh", (1.0,))  # type: ignore[arg-type]
    with pytest.raises(ContactMimicError, match="needs 2 numbers"):
        PrimitiveGeom("capsule", (0.1, 0.2, 0.3))
    with pytest.raises(ContactMimicError, match="positive"):
        PrimitiveGeom("box", (0.1, 0.0, 0.1))
    with pytest.raises(ContactMimicError, match="no parts"):
        ObjectCfg(name="x", kind="x", parts={})
    with pytest.raises(ContactMimicError, match="mass"):
        make_box(mass=0.0)
    with pytest.raises(ContactMimicError, match="not in the model"):
        object_body_id(compile_scene(SceneCfg(robot=robot_cfg())), make_box())


def test_an_object_kind_from_outside_is_registered_and_compiles(tmp_path: Path) -> None:
    """``register_object`` adds a kind (a stool made in the test, as a user's package
    would); a taken kind is one error; an installed package's entry point registers its
    kind on the first lookup."""
    import subprocess
    import sys

    from policy_helpers import fake_distribution

    from contactmimic.objects import object_maker, register_object

    def make_stool(pos=(0.0, 0.0, 0.0)) -> ObjectCfg:
        seat = PrimitiveGeom("cylinder", (0.18, 0.02), pos=(0.0, 0.0, 0.43))
        leg = PrimitiveGeom("box", (0.02, 0.02, 0.2), pos=(0.0, 0.0, 0.2))
        return ObjectCfg(name="stool", kind="stool", parts={"seat": (seat,), "legs": (leg,)},
                         pos=pos)

    register_object("stool", make_stool)
    try:
        register_object("stool", make_stool)  # the same maker again: no-op
        stool = object_maker("stool")()
        m = compile_scene(SceneCfg(robot=robot_cfg(), editors=[object_editor(stool)]))
        assert m.geom("stool/seat/0").size[0] == pytest.approx(0.18)
        with pytest.raises(ContactMimicError, match="'chair' is registered already"):
            register_object("chair", make_stool)
        with pytest.raises(ContactMimicError, match="unknown object kind 'stol' \\(did you"):
            object_maker("stol")
    finally:
        OBJECT_MAKERS.pop("stool", None)

    (tmp_path / "my_cm_objects.py").write_text(
        "from contactmimic.objects import make_box, register_object\n"
        "def register():\n"
        "    register_object('crate', lambda **kw: make_box(size=(0.5, 0.4, 0.3), **kw))\n")
    fake_distribution(tmp_path, "my-cm-objects",
                      "[contactmimic.objects]\ncrates = my_cm_objects:register\n")
    code = ("from contactmimic.objects import object_maker\n"
            "print(object_maker('crate')().parts['surface'][0].size)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)},
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "(0.25, 0.2, 0.15)" in proc.stdout
