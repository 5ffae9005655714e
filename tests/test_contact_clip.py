"""From a glTF sequence with its object to a trained Contact-Clip policy (CPU, the real
simulator): tools/import_humoto.py writes the clip, its far variants, the timeline and the
report; the clip keeps the robot out of the object, labels the synthetic hand's contact,
trains with ``cm-train --task Contact-Clip`` and evaluates with ``cm-eval``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from glb_builder import STAND_AT, STAND_POST, STAND_TOP, reach_sequence
from test_cli import one_error_line, run

from contactmimic.motion.clip import MotionClip, load_clip
from contactmimic.objects.mjcf import object_editor
from contactmimic.objects.serialize import object_from_dict
from contactmimic.retarget.humoto import G1_LEG_LENGTH_M
from contactmimic.retarget.labels import contact_distances
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import robot_cfg
from contactmimic.sim.scene import SceneCfg, compile_scene

REPO = Path(__file__).resolve().parents[1]
TOOL = REPO / "tools" / "import_humoto.py"
PART_MAP = {"Stand": {"top": [0], "post": [1]}}
SCALE = G1_LEG_LENGTH_M / 0.82  # the synthetic human's leg is 42 + 40 cm


def import_tool(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [__import__("sys").executable, str(TOOL), *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
    )


@pytest.fixture(scope="module")
def imported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("contact_clip")
    (root / "reach.glb").write_bytes(reach_sequence())
    (root / "map.json").write_text(json.dumps(PART_MAP))
    out = root / "my" / "reach.npz"
    proc = import_tool(str(root / "reach.glb"), "--part-map", str(root / "map.json"),
                       "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "| reach |" in proc.stdout and "right_wrist_yaw:top" in proc.stdout
    return out


def _qpos(clip: MotionClip, m: mujoco.MjModel) -> np.ndarray:
    """(T, nq) of the robot from the clip (the object, fixed, is a mocap body)."""
    from contactmimic.motion.fk import joint_qpos_adr

    q = np.tile(m.qpos0, (clip.num_frames, 1))
    adr = int(m.jnt_qposadr[m.body("pelvis").jntadr[0]])
    q[:, adr : adr + 3] = clip.root_pos
    q[:, adr + 3 : adr + 7] = clip.root_quat
    q[:, joint_qpos_adr(m, g1.JOINT_NAMES)] = clip.joint_pos
    return q


def _robot_object_distance(clip: MotionClip, obj_dict: dict) -> np.ndarray:
    """(T,) smallest signed distance between any robot collision geom and any object geom."""
    obj = object_from_dict(obj_dict)
    m = compile_scene(SceneCfg(robot=robot_cfg(), editors=(object_editor(obj),)))
    d = mujoco.MjData(m)
    robot = {m.body(b).id for b in clip.body_names}
    rgeoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in robot and m.geom_contype[g]]
    ogeoms = [g for g in range(m.ngeom) if (m.geom(g).name or "").startswith(f"{obj.name}/")]
    out = np.empty(clip.num_frames)
    for t, q in enumerate(_qpos(clip, m)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        out[t] = min(mujoco.mj_geomDistance(m, d, a, b, 0.05, None)
                     for a in rgeoms for b in ogeoms)
    return out


def test_import_writes_clip_far_variants_timeline_and_report(imported: Path) -> None:
    for name in ("reach.npz", "reach_far_50mm.npz", "reach_far_75mm.npz", "reach_far_100mm.npz",
                 "reach_timeline.png", "reach_report.md", "reach_report.json"):
        assert (imported.parent / name).is_file(), name
    clip = load_clip(imported, expected_joint_names=g1.JOINT_NAMES)
    meta = clip.metadata
    assert meta["far_variants"] == {"0.05": "reach_far_50mm.npz", "0.075": "reach_far_75mm.npz",
                                    "0.1": "reach_far_100mm.npz"}
    assert meta["target_bodies"] == ["right_wrist_yaw_link"] and meta["target_parts"] == ["top"]
    report = json.loads((imported.parent / "reach_report.json").read_text())
    assert report["max_penetration_m"] <= 0.005
    assert set(report["far"]) == set(meta["far_variants"].values())
    # the report scores the reference on its own contact rewards, and says it in Markdown
    score = report["reference_score"]
    assert score["frames"] == 8 and score["distance_penalty"] <= 0.0
    assert 0.0 <= score["label_match"] <= 1.0 and isinstance(score["passes"], bool)
    assert "on its own contact rewards" in (imported.parent / "reach_report.md").read_text()


def test_object_is_fitted_boxes_per_part(imported: Path) -> None:
    """The stand's two primitives become two parts, one box each, at the scaled size (glTF
    (x, y, z) half-sizes -> robot (z, x, y)), fixed (it does not move), mass = density x V."""
    clip = load_clip(imported)
    obj = object_from_dict(clip.metadata["object"])
    assert obj.part_names == ("top", "post") == clip.object_part_names
    assert obj.fixed and clip.object_pose is None
    np.testing.assert_allclose(obj.quat, (1.0, 0.0, 0.0, 0.0), atol=1e-9)
    for part, (half, centre) in (("top", STAND_TOP), ("post", STAND_POST)):
        (box,) = obj.parts[part]
        expected = 0.01 * SCALE * np.array([half[2], half[0], half[1]])
        np.testing.assert_allclose(sorted(box.size), sorted(expected), rtol=1e-4)
        # world centre: glTF (x, y, z) -> (z, x, y), cm -> m, scaled about the hips' foot
        # point (the origin here)
        world = 0.01 * SCALE * np.array([STAND_AT[2] + centre[2], STAND_AT[0] + centre[0],
                                         STAND_AT[1] + centre[1]])
        np.testing.assert_allclose(np.add(obj.pos, box.pos), world, atol=1e-5)
    assert obj.mass == pytest.approx(500.0 * obj.volume)


def test_robot_stays_out_of_the_object(imported: Path) -> None:
    clip = load_clip(imported)
    for name in ("reach.npz", "reach_far_50mm.npz", "reach_far_100mm.npz"):
        far = load_clip(imported.parent / name)
        assert _robot_object_distance(far, clip.metadata["object"]).min() > -0.005, name


def test_labels_where_the_hand_touches_the_top(imported: Path) -> None:
    """The hand starts 32 cm (unscaled) above the top and rests on it from about 0.5 s: the
    label is on exactly where the hand's geometry is within 1 cm of the top."""
    clip = load_clip(imported)
    obj = object_from_dict(clip.metadata["object"])
    m = compile_scene(SceneCfg(robot=robot_cfg(), editors=(object_editor(obj),)))
    dist = contact_distances(m, _qpos(clip, m), obj, distmax=1.0)
    hand = g1.CONTACT_BODIES.index("right_wrist_yaw_link")
    top = obj.part_names.index("top")
    labels = clip.contact_labels
    assert labels[0].sum() == 0 and dist[0, hand, top] > 0.1
    hold = slice(int(0.8 * clip.fps), None)
    assert labels[hold, hand, top].all()
    assert (dist[hold, hand, top] < 0.01).all()
    np.testing.assert_array_equal(labels[:, hand, top], dist[:, hand, top] < 0.01)
    assert labels[:, :, obj.part_names.index("post")].sum() == 0


@pytest.mark.parametrize(("name", "inflation"),
                         [("reach_far_50mm.npz", 0.05), ("reach_far_75mm.npz", 0.075),
                          ("reach_far_100mm.npz", 0.10)])
def test_far_variants_keep_their_inflation(imported: Path, name: str, inflation: float) -> None:
    far = load_clip(imported.parent / name)
    assert far.metadata["variant"] == "inflated"
    assert far.metadata["inflation_m"] == pytest.approx(inflation)
    obj = object_from_dict(far.metadata["object"])  # the original geometry
    m = compile_scene(SceneCfg(robot=robot_cfg(), editors=(object_editor(obj),)))
    dist = contact_distances(m, _qpos(far, m), obj, distmax=1.0)
    hand = g1.CONTACT_BODIES.index("right_wrist_yaw_link")
    assert dist[:, hand, obj.part_names.index("top")].min() >= inflation
    assert far.contact_labels[:, hand, obj.part_names.index("top")].sum() == 0


def test_clip_trains_plays_and_evaluates(imported: Path, tmp_path: Path) -> None:
    proc = run("contactmimic.cli.train", "--task", "Contact-Clip", "--clip", str(imported),
               "--num-envs", "2", "--max-iterations", "2", "--device", "cpu",
               "--log-dir", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = (tmp_path / "contact_clip").iterdir()
    record = json.loads((run_dir / "run.json").read_text())
    assert record["task_options"] == {"clip": str(imported.resolve())}
    assert record["iterations"] == 2
    out = tmp_path / "eval"
    proc = run("contactmimic.cli.eval", "--checkpoint", str(run_dir / "model_1.pt"),
               "--episodes", "2", "--max-steps", "10", "--device", "cpu", "--out", str(out),
               cwd=tmp_path)  # another folder: the run's absolute clip path rebuilds the env
    assert proc.returncode == 0, proc.stderr
    result = json.loads((out / "results.json").read_text())
    assert result["task"] == "Contact-Clip"
    assert result["key_joint"] == "right_shoulder_pitch_joint"
    assert result["ref_contact_bodies"]["near_on"] > 0.5
    proc = run("contactmimic.cli.play", "--checkpoint", str(run_dir / "model_1.pt"),
               "--num-envs", "1", "--steps", "5", "--device", "cpu",
               "--export-onnx", str(tmp_path / "policy.onnx"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "policy.onnx").is_file()

    # Shipped, the policy carries its clip: it evaluates with the original clip gone.
    proc = subprocess.run([sys.executable, str(REPO / "tools" / "ship_policy.py"), str(run_dir),
                           "--out", str(tmp_path / "shipped")], cwd=REPO, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    shipped = tmp_path / "shipped"
    assert json.loads((shipped / "run.json").read_text())["task_options"] == {
        "clip": "clip/reach.npz"}
    assert sorted(p.name for p in (shipped / "clip").iterdir()) == [
        "reach.npz", "reach_far_100mm.npz", "reach_far_50mm.npz", "reach_far_75mm.npz"]
    hidden = imported.parent.with_name("hidden")
    imported.parent.rename(hidden)
    try:
        proc = run("contactmimic.cli.eval", "--policy", str(shipped), "--episodes", "2",
                   "--max-steps", "5", "--device", "cpu", "--out", str(tmp_path / "eval2"),
                   cwd=tmp_path)
    finally:
        hidden.rename(imported.parent)
    assert proc.returncode == 0, proc.stderr


def test_a_moving_object_is_free_keeps_its_track_and_trains(tmp_path: Path) -> None:
    """The stand slides 6 cm (unscaled) along glTF z while the hand reaches for it: it is
    imported free, with its track (glTF z -> robot x), the robot kept out of it along the
    way, the hand labelled on its top; Contact-Clip trains on it (the object starts where
    the track has it)."""
    slide = 6.0
    (tmp_path / "slide.glb").write_bytes(reach_sequence(slide_cm=slide))
    (tmp_path / "map.json").write_text(json.dumps(PART_MAP))
    out = tmp_path / "my" / "slide.npz"
    proc = import_tool(str(tmp_path / "slide.glb"), "--part-map", str(tmp_path / "map.json"),
                       "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    clip = load_clip(out, expected_joint_names=g1.JOINT_NAMES)
    obj = object_from_dict(clip.metadata["object"])
    assert not obj.fixed and obj.mass == pytest.approx(500.0 * obj.volume)
    track = clip.object_pose
    assert track is not None and track.shape == (clip.num_frames, 7)
    np.testing.assert_allclose(track[-1, :3] - track[0, :3], (0.01 * SCALE * slide, 0.0, 0.0),
                               atol=1e-3)
    np.testing.assert_allclose(track[:, 3:], np.tile((1.0, 0.0, 0.0, 0.0), (len(track), 1)),
                               atol=1e-6)
    report = json.loads((out.parent / "slide_report.json").read_text())
    assert report["fixed"] is False and report["max_penetration_m"] <= 0.005
    hand = g1.CONTACT_BODIES.index("right_wrist_yaw_link")
    assert clip.contact_labels[-10:, hand, obj.part_names.index("top")].all()
    proc = run("contactmimic.cli.train", "--task", "Contact-Clip", "--clip", str(out),
               "--num-envs", "2", "--max-iterations", "1", "--device", "cpu",
               "--log-dir", str(tmp_path / "logs"))
    assert proc.returncode == 0, proc.stderr


def test_other_objects_join_the_scene_fixed_and_the_robot_keeps_out_of_them(
    tmp_path: Path,
) -> None:
    """--with-objects Crate: a static second object (no animation in the file) enters the
    clip's scene fixed where it stands, fitted from its own part-map entry; the labels cover
    both objects as entity/part, the hand's contact is on Stand/top, nothing touches the
    crate, and Contact-Clip builds the two entities from the clip."""
    from contactmimic.registry import get_task

    (tmp_path / "two.glb").write_bytes(reach_sequence(crate=True))
    (tmp_path / "map.json").write_text(json.dumps({**PART_MAP, "Crate": {"body": [0]}}))
    out = tmp_path / "my" / "two.npz"
    proc = import_tool(str(tmp_path / "two.glb"), "--part-map", str(tmp_path / "map.json"),
                       "--object", "Stand", "--with-objects", "Crate", "--far-cm", "",
                       "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    clip = load_clip(out, expected_joint_names=g1.JOINT_NAMES)
    assert clip.object_name == "Stand"
    assert clip.object_part_names == ("Stand/top", "Stand/post", "Crate/body")
    assert clip.metadata["target_parts"] == ["Stand/top"]
    crate = object_from_dict(clip.metadata["objects"][1])
    assert crate.name == "Crate" and crate.fixed
    np.testing.assert_allclose(crate.pos, (0.30 * SCALE, 0.50 * SCALE, 0.0), atol=1e-3)
    hand = g1.CONTACT_BODIES.index("right_wrist_yaw_link")
    assert clip.contact_labels[-10:, hand, 0].all()
    assert not clip.contact_labels[..., 2].any()  # nothing touches the crate
    report = json.loads((out.parent / "two_report.json").read_text())
    assert report["objects"] == ["Stand", "Crate"] and report["max_penetration_m"] <= 0.005
    spec = get_task("Contact-Clip")
    env = spec.make_env(spec.env_cfg(clip=str(out)), num_envs=1, device="cpu")
    assert list(env.scene) == ["Stand", "Crate"]
    assert env.scene.contacts.part_names == clip.object_part_names
    env.close()


def test_with_objects_naming_an_unknown_or_the_target_object_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "two.glb").write_bytes(reach_sequence(crate=True))
    base = [str(tmp_path / "two.glb"), "--object", "Stand", "--out", str(tmp_path / "o.npz")]
    line = _tool_error(import_tool(*base, "--with-objects", "Shelf"))
    assert "no animated object node 'Shelf' (--with-objects)" in line
    line = _tool_error(import_tool(*base, "--with-objects", "Stand,Crate"))
    assert "--with-objects names the target object 'Stand'" in line


# ----------------------------------------------------------------------------- bad inputs
def _tool_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 1, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    return lines[0]


def test_glb_without_object_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "bare.glb").write_bytes(reach_sequence(with_object=False))
    line = _tool_error(import_tool(str(tmp_path / "bare.glb"), "--out", str(tmp_path / "c.npz")))
    assert "has no animated object" in line and "--body-only" in line


def test_part_map_naming_no_faces_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "reach.glb").write_bytes(reach_sequence())
    (tmp_path / "map.json").write_text(json.dumps({"Chair": {"seat": [0]}}))
    line = _tool_error(import_tool(str(tmp_path / "reach.glb"), "--part-map",
                                   str(tmp_path / "map.json"), "--out", str(tmp_path / "c.npz")))
    assert "names no faces of object 'Stand'" in line and "['Chair']" in line


def test_clip_without_labels_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "reach.glb").write_bytes(reach_sequence())
    bare = tmp_path / "bare.npz"
    proc = import_tool(str(tmp_path / "reach.glb"), "--out", str(bare), "--body-only",
                       "--max-frames", "4")
    assert proc.returncode == 0, proc.stderr
    line = one_error_line(run("contactmimic.cli.train", "--task", "Contact-Clip", "--clip",
                              str(bare), "--device", "cpu"))
    assert "has no contact_labels" in line and "tools/import_humoto.py" in line


def test_contact_clip_options_are_checked() -> None:
    line = one_error_line(run("contactmimic.cli.train", "--task", "Contact-Clip"))
    assert "needs --clip" in line and "tools/import_humoto.py" in line
    line = one_error_line(run("contactmimic.cli.train", "--task", "Track-Stand-Squat",
                              "--clip", "x.npz"))
    assert "takes no --clip" in line and "Contact-Clip" in line


def test_target_option_replaces_the_clip_target(imported: Path) -> None:
    from contactmimic.errors import ContactMimicError
    from contactmimic.tasks.contact.config.g1.clip_env_cfg import make_contact_clip_env_cfg

    cfg = make_contact_clip_env_cfg(str(imported), target="left_wrist_yaw:post,pelvis:post",
                                    mode="tp_fp")
    motion = cfg.commands["motion"]
    assert motion.target_bodies == ["left_wrist_yaw_link", "pelvis"]
    assert motion.target_parts == ["post"]
    assert motion.far_clip_path == tuple(
        str(imported.parent / f"reach_far_{mm}mm.npz") for mm in (50, 75, 100))
    assert cfg.rewards["contact_label_match"].params["mode"] == "tp_fp"
    with pytest.raises(ContactMimicError, match="no part 'seat'"):
        make_contact_clip_env_cfg(str(imported), target="pelvis:seat")


def test_target_option_reaches_the_command(imported: Path) -> None:
    """In the env, --target sets the command's task mask and the metadata eval reads."""
    import torch

    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.tasks.contact.config.g1.clip_env_cfg import make_contact_clip_env_cfg

    cfg = make_contact_clip_env_cfg(str(imported), target="left_wrist_yaw:post")
    env = ManagerBasedRLEnv(cfg, num_envs=1, device="cpu")
    cmd = env.command_manager.get_term("motion")
    expected = torch.zeros_like(cmd.task_mask)
    expected[g1.CONTACT_BODIES.index("left_wrist_yaw_link"), cmd.part_names.index("post")] = 1.0
    torch.testing.assert_close(cmd.task_mask, expected)
    assert cmd.clip.metadata["target_bodies"] == ["left_wrist_yaw_link"]
    assert cmd.clip.metadata["target_parts"] == ["post"]
    assert len(cmd.clips) == 4  # the clip and its 5, 7.5 and 10 cm far variants
    assert cmd.far_inflations_m == pytest.approx((0.05, 0.075, 0.10))


def test_part_boxes_weld_split_vertices_and_cap_the_count() -> None:
    """A box exported with its own three vertices per triangle (as glTF exporters write
    normals) is one piece, one box; a rotated box is fitted with its orientation; pieces
    beyond max_boxes share one box."""
    import trimesh

    from contactmimic.retarget.humoto_fit import part_boxes

    corners, faces = _unit_box()
    soup = trimesh.Trimesh(corners[faces].reshape(-1, 3), np.arange(36).reshape(12, 3),
                           process=False)
    (box,) = part_boxes(soup, np.arange(12), max_boxes=8)
    np.testing.assert_allclose(sorted(box.size), [0.1, 0.2, 0.3], atol=1e-9)
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    turned = trimesh.Trimesh(corners @ rot.T + 1.0, faces, process=False)
    (box,) = part_boxes(turned, np.arange(12), max_boxes=8)
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.array(box.quat))
    local = (corners @ rot.T) @ m.reshape(3, 3)  # the corners in the box frame
    np.testing.assert_allclose(np.abs(local).max(0), box.size, atol=1e-9)
    np.testing.assert_allclose(box.pos, (1.0, 1.0, 1.0), atol=1e-9)
    shifts = [np.array([3.0 * k, 0.0, 0.0]) for k in range(5)]
    many = trimesh.util.concatenate(
        [trimesh.Trimesh(corners + d, faces, process=False) for d in shifts])
    boxes = part_boxes(many, np.arange(60), max_boxes=3)
    assert len(boxes) == 4  # pieces 3 and 4 (x = 9, 12) share the last box
    assert sorted(boxes[-1].size) == pytest.approx([0.2, 0.3, 1.6])
    assert boxes[-1].pos == pytest.approx((10.5, 0.0, 0.0), abs=1e-9)


def _unit_box() -> tuple[np.ndarray, np.ndarray]:
    from glb_builder import _box

    return _box((0.1, 0.2, 0.3), (0.0, 0.0, 0.0))
