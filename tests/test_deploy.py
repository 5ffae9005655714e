"""The deploy check: the numpy observation built from C MuJoCo equals the env's actor
observation term by term, the ONNX actions under onnxruntime equal the torch policy's, the
metadata contract fails one field at a time, and the plant's PD loop, latency, gain and
friction perturbations and contact forces do what they say."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
from policy_helpers import perturbed_actor

from contactmimic.deploy.contract import DeployContractError, parse_contract
from contactmimic.deploy.episode import OnnxPolicy, schedule_labels
from contactmimic.deploy.observation import ObservationBuilder, ObservationInputs
from contactmimic.deploy.plant import DeployPlant, Perturbation
from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.eval.rollout import start_set
from contactmimic.motion.clip import load_clip
from contactmimic.registry import get_task
from contactmimic.rl.deploy_contract import deploy_metadata, write_scene_xml
from contactmimic.rl.export import export_onnx

REPO = Path(__file__).resolve().parents[1]
CONTACT_TASK = "Sit-And-Squat"
TRACKING_TASK = "Track-Stand-Squat"


def nominal_env(task: str, num_envs: int) -> ManagerBasedRLEnv:
    """The task's env with the nominal robot (no start-up randomisation: the deploy check
    runs the robot as specified) and no observation noise."""
    cfg = get_task(task).env_cfg()
    cfg.events = {}
    for group in cfg.observations.values():
        group.enable_corruption = False
    return ManagerBasedRLEnv(cfg, num_envs=num_envs, device="cpu")


@pytest.fixture(scope="module")
def contact_env() -> Iterator[ManagerBasedRLEnv]:
    torch.manual_seed(0)
    env = nominal_env(CONTACT_TASK, 2)
    yield env
    env.close()


@pytest.fixture(scope="module")
def exported(contact_env: ManagerBasedRLEnv, tmp_path_factory: pytest.TempPathFactory
             ) -> tuple[Path, object]:
    """A Sit-And-Squat actor with non-trivial weights and normaliser, exported."""
    actor = perturbed_actor(contact_env, CONTACT_TASK, seed=2, obs_scale=2.0, obs_shift=0.5,
                            weight_noise=0.05)
    folder = tmp_path_factory.mktemp("deploy_policy")
    export_onnx(actor, contact_env, CONTACT_TASK, folder / "policy.onnx")
    return folder, actor


def _copy_world(env: ManagerBasedRLEnv, w: int, model: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(model)
    d.qpos[:] = env.sim.qpos[w].numpy()
    d.qvel[:] = env.sim.qvel[w].numpy()
    if model.nmocap:
        d.mocap_pos[:] = env.sim.mocap_pos[w].numpy()
        d.mocap_quat[:] = env.sim.mocap_quat[w].numpy()
    mujoco.mj_forward(model, d)
    return d


def _assert_parity(env: ManagerBasedRLEnv, task: str, tmp: Path, steps: int = 4) -> None:
    """Term by term, every world, after a start on the reference and a few random steps."""
    contract = parse_contract(deploy_metadata(env, task))
    model = mujoco.MjModel.from_xml_path(str(write_scene_xml(env, tmp / "scene.xml")))
    clip = load_clip(REPO / contract.clip)
    builder = ObservationBuilder(contract, model, clip)
    cmd = env.command_manager.get_term("motion")
    terms = env.observation_manager.terms["actor"]
    gen = torch.Generator().manual_seed(3)
    checked = 0
    for step in range(steps + 1):
        if step:
            env.step(0.3 * torch.randn(env.num_envs, 29, generator=gen))
        actor_obs = env.observation_manager.compute_group("actor")
        for w in range(env.num_envs):
            data = _copy_world(env, w, model)
            command = None
            if contract.contact is not None:
                command = cmd.contact_command[w].numpy()
            inputs = ObservationInputs(data, int(cmd.time_steps[w]),
                                       env.action_manager.action[w].numpy(), command)
            for spec, term in zip(contract.terms, terms, strict=True):
                want = term(env).reshape(env.num_envs, -1)[w].numpy()
                got = builder.term(spec.kind, inputs)
                np.testing.assert_allclose(got, want, atol=1e-5, rtol=0,
                                           err_msg=f"term {spec.name}, world {w}, step {step}")
                checked += 1
            np.testing.assert_allclose(builder.build(inputs)[0], actor_obs[w].numpy(),
                                       atol=1e-5, rtol=0)
    assert checked == (steps + 1) * env.num_envs * len(contract.terms)


def test_numpy_observation_equals_the_contact_actor_observation(
        contact_env: ManagerBasedRLEnv, tmp_path: Path) -> None:
    start_set(contact_env, "near_on")
    cmd = contact_env.command_manager.get_term("motion")
    # world 1 on another frame, label flipped: the contact command differs between worlds
    world1 = torch.tensor([False, True])
    cmd.start_episode(world1, 180, flip=True)
    contact_env.refresh_after_state_write(world1)
    _assert_parity(contact_env, CONTACT_TASK, tmp_path)


def test_numpy_observation_equals_the_tracking_actor_observation(tmp_path: Path) -> None:
    env = nominal_env(TRACKING_TASK, 2)
    try:
        kinds = [t.kind for t in parse_contract(deploy_metadata(env, TRACKING_TASK)).terms]
        assert {"base_lin_vel_b", "reference_anchor_pos_b"} <= set(kinds)  # BeyondMimic's
        env.reset()
        _assert_parity(env, TRACKING_TASK, tmp_path)
    finally:
        env.close()


def test_label_modes_are_the_command_s(contact_env: ManagerBasedRLEnv) -> None:
    """``clip`` = cm-eval near+on, ``off`` = near+off (flip), ``on`` = cm-play's override."""
    cmd = contact_env.command_manager.get_term("motion")
    contract = parse_contract(deploy_metadata(contact_env, CONTACT_TASK))
    mask = contract.contact.task_mask()
    clip = load_clip(REPO / contract.clip)
    both = torch.ones(2, dtype=torch.bool)
    for mode, flip in (("clip", False), ("off", True)):
        cmd.start_episode(both, 200, flip=flip)
        got = schedule_labels(clip, mask, mode, 200)
        np.testing.assert_array_equal(got, cmd.target_labels[0].numpy())
    cmd.set_contact_override(1.0)
    try:
        np.testing.assert_array_equal(schedule_labels(clip, mask, "on", 5),
                                      cmd.target_labels[0].numpy())
    finally:
        cmd.set_contact_override(None)
    assert schedule_labels(clip, mask, "clip", 200).sum() > 0  # the clip sits at frame 200


def test_onnx_runtime_actions_equal_the_torch_policy(contact_env: ManagerBasedRLEnv,
                                                     exported: tuple[Path, object]) -> None:
    folder, actor = exported
    obs = contact_env.get_observations()
    with torch.no_grad():
        want = actor(obs).numpy()  # type: ignore[operator]
    policy = OnnxPolicy(folder / "policy.onnx")
    got = np.stack([policy(row[None].astype(np.float32)) for row in obs["actor"].numpy()])
    assert np.abs(want).max() > 1e-3
    # float32 sums in another order: actions of ~10 agree to ~1e-5
    np.testing.assert_allclose(got, want, atol=1e-4, rtol=1e-5)


def test_the_contract_carries_the_robot_cfg_s_gains(contact_env: ManagerBasedRLEnv) -> None:
    """kp, kd and effort are the env's RobotCfg numbers (the G1's constants, bit for bit,
    through the JSON and the deploy side's parsing), the MJCF's servos agree with them, and
    the action scale is the action term's."""
    from contactmimic.robots.g1 import constants as g1
    from contactmimic.sim.robot import GAIN_RTOL

    robot = contact_env.cfg.robot
    contract = parse_contract(deploy_metadata(contact_env, CONTACT_TASK))
    for got, cfg_values, constant in ((contract.kp, robot.kp, g1.KP),
                                      (contract.kd, robot.kd, g1.KD),
                                      (contract.effort, robot.effort, g1.EFFORT)):
        assert cfg_values == constant
        np.testing.assert_array_equal(got, np.array(constant))
    m, act = contact_env.mj_model, contact_env.robot.actuator_idx.numpy()
    np.testing.assert_allclose(m.actuator_gainprm[act, 0], contract.kp, rtol=GAIN_RTOL, atol=0)
    np.testing.assert_allclose(-m.actuator_biasprm[act, 2], contract.kd, rtol=GAIN_RTOL, atol=0)
    np.testing.assert_array_equal(m.actuator_forcerange[act, 1], contract.effort)
    scale = contact_env.action_manager.terms["joint_pos"].scale
    np.testing.assert_array_equal(contract.action_scale, scale.numpy().astype(np.float64))
    np.testing.assert_allclose(contract.action_scale, robot.action_scale, rtol=1e-6)


def test_a_missing_or_unknown_field_is_named(contact_env: ManagerBasedRLEnv) -> None:
    meta = deploy_metadata(contact_env, CONTACT_TASK)
    parse_contract(meta)
    for key in ("kp", "observation_terms", "anchor_body"):
        broken = {k: v for k, v in meta.items() if k != key}
        with pytest.raises(DeployContractError, match=f"'{key}' is missing"):
            parse_contract(broken)
    with pytest.raises(DeployContractError, match="'contact_geoms' is missing"):
        parse_contract({k: v for k, v in meta.items() if k != "contact_geoms"})
    with pytest.raises(DeployContractError, match="'gain_schedule' is unknown"):
        parse_contract({**meta, "gain_schedule": "[]"})
    terms = json.loads(meta["observation_terms"])
    terms[0]["kind"] = "python:my_lab.height_map"
    with pytest.raises(DeployContractError, match=r"my_lab\.height_map"):
        parse_contract({**meta, "observation_terms": json.dumps(terms)})


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "contactmimic.cli.deploy_check", *args],
                          capture_output=True, text=True, cwd=REPO, timeout=600)


def test_deploy_check_cli_reports_every_run_without_torch(exported: tuple[Path, object],
                                                          tmp_path: Path) -> None:
    folder, _ = exported
    (folder / "eval").mkdir(exist_ok=True)
    stats = {"mean": 0.5, "std": 0.1}
    (folder / "eval" / "results.json").write_text(json.dumps(
        {"episodes": 16, "max_steps": None, "sets": {s: {"contact_bodies": stats, "mpjpe_cm": stats,
                                      "failure_rate": stats} for s in ("near_on", "near_off")}}))
    out = tmp_path / "out"
    code = ("import runpy, sys; sys.argv = ['cm-deploy-check'] + sys.argv[1:]\n"
            "try:\n    runpy.run_module('contactmimic.cli.deploy_check', run_name='__main__')\n"
            "except SystemExit as e:\n    assert not e.code, e.code\n"
            "print('LOADED', sorted(m for m in ('torch', 'warp', 'mujoco_warp') "
            "if m in sys.modules))\n")
    proc = subprocess.run(
        [sys.executable, "-c", code, "--policy", str(folder), "--max-steps", "25",
         "--latency-ms", "20", "--kp-scale", "0.8", "--friction-scale", "0.5", "--push", "1",
         "--video", str(tmp_path / "deploy.mp4"), "--out", str(out)],
        capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "LOADED []" in proc.stdout
    report = json.loads((out / "deploy.json").read_text())
    runs = [(r["perturbation"], r["labels"]) for r in report["runs"]]
    assert runs == [(p, m) for p in ("nominal", "latency 20 ms", "kp x0.8", "friction x0.5",
                                     "1 pushes of 0.5 m/s") for m in ("clip", "off")]
    for r in report["runs"]:
        assert r["metrics"]["mpjpe_cm"]["mean"] > 0.0 and r["metrics"]["steps"] >= 1
    table = (out / "deploy.md").read_text()
    assert "| cm-eval (16 episodes, whole clip) | near_on | - | - | 0.5 |" in table
    assert "| cm-eval (16 episodes, whole clip) | near_off | - | - | 0.5 |" in table
    import re

    steps, ended = re.search(r"\| deploy: nominal \| clip \| ([^|]+) \| ([^|]+) \|", table).groups()
    first = report["runs"][0]["metrics"]
    assert steps.strip() == f"{first['steps']} of 25"
    assert ended.strip() == (f"failed: {first['failures'][0]}" if first["failures"]
                             else "ran to the end")
    import imageio.v2 as imageio

    frames = [f for f in imageio.get_reader(str(tmp_path / "deploy.mp4"))]  # list(): len inf
    assert len(frames) == 25 and frames[5].std() > 5.0


def test_deploy_check_video_needs_no_gl_setting(exported: tuple[Path, object],
                                               tmp_path: Path) -> None:
    """docs/deploy.md's --video example as written: with MUJOCO_GL unset the command picks
    an offscreen backend itself (no GLFW warnings, no error)."""
    folder, _ = exported
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    video = tmp_path / "dc.mp4"
    proc = subprocess.run(
        [sys.executable, "-m", "contactmimic.cli.deploy_check", "--policy", str(folder),
         "--contact", "clip", "--toggle", "0.1:off", "--max-steps", "8", "--video", str(video),
         "--out", str(tmp_path / "out"), "--quiet"],
        capture_output=True, text=True, cwd=REPO, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "GLFW" not in proc.stderr and "error" not in proc.stderr.lower(), proc.stderr
    import imageio.v2 as imageio

    frames = [f for f in imageio.get_reader(str(video))]
    ran = json.loads((tmp_path / "out" / "deploy.json").read_text())["runs"][0]["metrics"]
    assert len(frames) == ran["steps"] and frames[0].std() > 5.0


def test_deploy_check_cli_errors_are_one_line(exported: tuple[Path, object],
                                              tmp_path: Path) -> None:
    import onnx

    folder, _ = exported
    model = onnx.load(str(folder / "policy.onnx"))
    keep = [p for p in model.metadata_props if p.key != "anchor_body"]
    del model.metadata_props[:]
    model.metadata_props.extend(keep)
    bad = tmp_path / "policy.onnx"
    onnx.save(model, str(bad))
    (tmp_path / "scene.xml").write_text((folder / "scene.xml").read_text())
    cases = [
        (("--onnx", str(bad)), "'anchor_body' is missing"),
        (("--policy", str(tmp_path / "nowhere")), "has no policy.onnx"),
        (("--policy", str(folder), "--toggle", "soon:off"), "is not TIME:MODE"),
        (("--policy", str(folder), "--pd-rate", "130"), "not a whole multiple"),
        (("--policy", str(folder), "--push", "0"), "--push"),
    ]
    for args, message in cases:
        proc = _cli(*args)
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert proc.returncode == 2 and len(lines) == 1, (args, proc.stderr)
        assert message in lines[0], (args, lines[0])


# the plant ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plant_parts(exported: tuple[Path, object]) -> tuple[Path, object, object]:
    folder, _ = exported
    contract = parse_contract(OnnxPolicy(folder / "policy.onnx").metadata)
    return folder / "scene.xml", contract, load_clip(REPO / contract.clip)


def test_pd_torque_gain_scale_and_latency(plant_parts: tuple) -> None:
    scene, contract, clip = plant_parts
    target = np.asarray(clip.joint_pos[0], dtype=np.float64) + 0.05
    for latency_ms, kp_scale in ((0.0, 1.0), (20.0, 0.5)):
        plant = DeployPlant(scene, contract, 1000.0, Perturbation(latency_ms=latency_ms,
                                                                  kp_scale=kp_scale))
        plant.place_on_reference(clip, 0)
        a = plant.addr
        q0 = plant.data.qpos[a.joint_qpos].copy()
        qd0 = plant.data.qvel[a.joint_dof].copy()
        plant.control_step(target)
        # the first physics step's torque came from the target in force then
        held = target if latency_ms == 0 else np.asarray(clip.joint_pos[0], dtype=np.float64)
        assert np.allclose(plant.target, held)
        plant.place_on_reference(clip, 0)
        plant._pending.clear()
        plant.target = target
        plant.delay_steps = 0
        plant.substeps, keep = 1, plant.substeps
        plant.control_step(target)
        plant.substeps = keep
        want = np.clip(contract.kp * kp_scale * (target - q0) - contract.kd * qd0,
                       -contract.effort, contract.effort)
        np.testing.assert_allclose(plant.torque, want, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(plant.data.actuator_force[a.actuators], want, rtol=1e-6,
                                   atol=1e-6)
    late = DeployPlant(scene, contract, 1000.0, Perturbation(latency_ms=20.0))
    late.place_on_reference(clip, 0)
    late.control_step(target)
    late.control_step(target)  # 20 ms later the first target is in force
    assert np.allclose(late.target, target)


def test_friction_scale_scales_every_geom(plant_parts: tuple) -> None:
    scene, contract, _ = plant_parts
    nominal = DeployPlant(scene, contract).model.geom_friction[:, 0].copy()
    scaled = DeployPlant(scene, contract, perturbation=Perturbation(friction_scale=0.5))
    np.testing.assert_allclose(scaled.model.geom_friction[:, 0], 0.5 * nominal)


def test_a_seated_robot_presses_on_the_seat(plant_parts: tuple) -> None:
    """Held by its servos on the reference where the clip sits, the robot rests on the seat:
    the pelvis pushes on it, and all bodies together with a good part of the robot's weight
    (the feet carry the rest), never more than all of it."""
    scene, contract, clip = plant_parts
    plant = DeployPlant(scene, contract)
    plant.place_on_reference(clip, 200)
    for _ in range(10):
        plant.control_step(np.asarray(clip.joint_pos[200], dtype=np.float64))
    force = plant.contact_force()
    seat = contract.contact.parts.index("seat")
    weight = float(plant.model.body_subtreemass[1]) * 9.81
    on_seat = force[:, seat]
    assert on_seat[contract.contact.bodies.index("pelvis")] > 50.0
    assert 0.2 * weight < on_seat.sum() < 1.2 * weight, (on_seat, weight)
    legs = contract.contact.parts.index("legs")
    assert force[:, legs].sum() < 1.0
