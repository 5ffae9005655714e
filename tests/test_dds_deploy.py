"""cm-deploy and cm-deploy-sim over a real DDS loopback: a stand-in onboard policy (the
Sit-And-Squat-Onboard actor with moved weights, exported as a shipped policy is) drives the
twin for 5 s; every message is counted (lost, out of order, bad CRC); the joint targets the
controller sent equal those of the in-process deploy check for the states it answered; bad
input and a twin that stops give one line and damping."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

pytest.importorskip("cyclonedds", reason="the DDS extra (pip install 'contactmimic[deploy]')")

from policy_helpers import perturbed_actor

from contactmimic.deploy.contract import parse_contract
from contactmimic.deploy.episode import OnnxPolicy
from contactmimic.deploy.observation import ObservationBuilder, ObservationInputs
from contactmimic.deploy.plant import DeployPlant
from contactmimic.deploy.safety import g1_safety
from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.motion.clip import load_clip
from contactmimic.registry import get_task
from contactmimic.rl.export import export_onnx

REPO = Path(__file__).resolve().parents[1]
TASK = "Sit-And-Squat-Onboard"
CLIP = REPO / "data" / "humoto_clips" / "sit_and_squat.npz"
DOMAIN = 40 + os.getpid() % 150
"""A domain of this test run's own (several runs on one machine do not hear each other)."""


@pytest.fixture(scope="module")
def standin(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    torch.manual_seed(0)
    cfg = get_task(TASK).env_cfg()
    cfg.events = {}
    env = ManagerBasedRLEnv(cfg, num_envs=1, device="cpu")
    try:
        actor = perturbed_actor(env, TASK, seed=2, obs_scale=1.0, obs_shift=0.0,
                                weight_noise=0.02)
        folder = tmp_path_factory.mktemp("standin")
        export_onnx(actor, env, TASK, folder / "policy.onnx")
    finally:
        env.close()
    yield folder


def start(module: str, *args: str, stdin: int = subprocess.DEVNULL) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", f"contactmimic.cli.{module}", *args],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ), stdin=stdin)


def twin(policy: Path, duration: float, record: Path | None = None) -> subprocess.Popen[str]:
    extra = ["--record", str(record)] if record else []
    return start("deploy_sim", "--dds", "--clip", str(CLIP), "--scene",
                 str(policy / "scene.xml"), "--domain-id", str(DOMAIN), "--duration",
                 str(duration), "--band-s", "1.2", *extra)


def controller(policy: Path, *args: str, stdin: int = subprocess.DEVNULL
               ) -> subprocess.Popen[str]:
    return start("deploy", "--onnx", str(policy / "policy.onnx"), "--dds", "--damping-s",
                 "0.3", "--ramp-s", "0.6", *args, stdin=stdin)


def finish(proc: subprocess.Popen[str], timeout: float = 60) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


def replay(policy: Path, ctrl: np.lib.npyio.NpzFile, sim: np.lib.npyio.NpzFile
           ) -> tuple[np.ndarray, np.ndarray]:
    """The in-process deploy check's joint targets for the twin's states the controller
    answered (the twin's whole MuJoCo state, with what the low state carries rounded to
    float32 as the message does), and the safety clamps of them."""
    onnx = OnnxPolicy(policy / "policy.onnx")
    contract = parse_contract(onnx.metadata)
    model = mujoco.MjModel.from_xml_path(str(policy / "scene.xml"))
    plant = DeployPlant(policy / "scene.xml", contract)
    builder = ObservationBuilder(contract, model, load_clip(CLIP))
    safety = g1_safety(contract)
    row = {int(t): i for i, t in enumerate(sim["tick"])}
    data = mujoco.MjData(model)
    last = np.zeros(contract.num_joints)
    targets, clamped = [], []
    for k, tick in enumerate(ctrl["tick"]):
        i = row[int(tick)]
        data.qpos[:], data.qvel[:] = sim["qpos"][i], sim["qvel"][i]
        a = builder.addr  # what the low state carries, as float32: IMU and encoders
        for arr, idx in ((data.qpos, np.r_[a.root_qpos + 3:a.root_qpos + 7, a.joint_qpos]),
                         (data.qvel, np.r_[a.root_dof + 3:a.root_dof + 6, a.joint_dof])):
            arr[idx] = arr[idx].astype(np.float32)
        mujoco.mj_forward(model, data)
        obs = builder.build(ObservationInputs(data, int(ctrl["frame"][k]), last,
                                              ctrl["label"][k]))
        last = onnx(obs)
        target = plant.targets_from_action(last)
        q, dq = builder.joint_pos(data), data.qvel[builder.addr.joint_dof]
        targets.append(target)
        clamped.append(safety.clamp(target, q, dq, contract.kp, contract.kd)[0])
    return np.array(targets), np.array(clamped)


def test_controller_drives_the_twin_over_dds(standin: Path, tmp_path: Path) -> None:
    sim_rec, ctrl_rec = tmp_path / "twin.npz", tmp_path / "controller.npz"
    sim = twin(standin, 8.0, sim_rec)
    ctl = controller(standin, "--domain-id", str(DOMAIN), "--duration", "5",
                     "--state-timeout-ms", "1000", "--record", str(ctrl_rec))
    rc, out, err = finish(ctl)
    assert rc == 0, out + err
    rc_sim, out_sim, err_sim = finish(sim)
    assert rc_sim == 0, out_sim + err_sim
    assert "damping\nramp\npolicy\n" in out
    c, s = np.load(ctrl_rec), np.load(sim_rec)
    report = (f"controller: {int(c['state_received'])} states, {int(c['state_lost'])} lost, "
              f"{int(c['state_out_of_order'])} out of order, {int(c['state_crc_errors'])} bad "
              f"CRC; twin: {int(s['received'])} of {int(c['commands'])} commands, "
              f"{int(s['lost'])} lost, {int(s['out_of_order'])} out of order, "
              f"{int(s['crc_errors'])} bad CRC; real-time factor {float(s['realtime_factor']):.2f}")
    print(report)
    assert not bool(c["torch_or_warp"])  # the controller's process: onnxruntime and numpy
    assert int(c["state_crc_errors"]) == int(s["crc_errors"]) == 0, report
    assert int(c["state_out_of_order"]) == int(s["out_of_order"]) == 0, report
    assert int(c["state_lost"]) == int(s["lost"]) == 0, report
    assert int(s["received"]) == int(c["commands"]), report  # every command arrived
    ticks = len(c["tick"])
    assert ticks >= 50, report  # at 50 Hz after 0.9 s of damping and ramp (a loaded CI: less)
    targets, clamped = replay(standin, c, s)
    np.testing.assert_allclose(c["targets"], targets, atol=1e-5, rtol=0)
    np.testing.assert_allclose(c["sent"], clamped, atol=1e-5, rtol=0)
    # what the twin received is what was sent, command by command
    received = dict(zip(s["command_seq"].tolist(), s["command_q"], strict=True))
    got = np.array([received[int(q)] for q in c["seq"]], dtype=np.float32)
    np.testing.assert_array_equal(got, c["sent"])


def test_standard_policy_is_refused(tmp_path: Path) -> None:
    rc, _, err = finish(start("deploy", "--policy", str(REPO / "policies" / "Sit-And-Squat"),
                              "--dds", "--domain-id", str(DOMAIN)))
    assert rc == 2
    assert "keypoints_b (reference_keypoints_b)" in one_line(err)


def test_no_interface_and_no_robot_are_one_line(standin: Path) -> None:
    rc, _, err = finish(controller(standin, "--interface", "nosuch0"))
    assert rc == 2 and "no network interface 'nosuch0'" in one_line(err)
    rc, out, err = finish(controller(standin, "--domain-id", str(DOMAIN + 1),
                                     "--connect-timeout", "1"))
    assert rc == 2 and "Nothing was commanded" in one_line(err), out


def test_a_twin_that_stops_gets_damping_and_one_line(standin: Path) -> None:
    sim = twin(standin, 4.0)
    ctl = controller(standin, "--domain-id", str(DOMAIN), "--duration", "20",
                     "--state-timeout-ms", "200")
    rc, out, err = finish(ctl)
    finish(sim)
    assert rc == 2, out + err
    assert "damping was sent" in one_line(err)


def test_keys_switch_the_label_and_stop(standin: Path, tmp_path: Path) -> None:
    """On a terminal: ``o`` turns the task pairs' label off (from ``--contact on``), ``q``
    stops (damping, exit 0)."""
    import pty

    master, slave = pty.openpty()
    record = tmp_path / "controller.npz"
    sim = twin(standin, 10.0)
    ctl = controller(standin, "--domain-id", str(DOMAIN), "--duration", "9", "--record",
                     str(record), "--state-timeout-ms", "1000", "--contact", "on", stdin=slave)
    os.close(slave)
    try:
        assert ctl.stdout is not None
        lines = []
        for line in ctl.stdout:
            lines.append(line)
            if line.strip() == "policy":
                break
        time.sleep(0.4)
        os.write(master, b"o")
        time.sleep(0.4)
        os.write(master, b"q")
        rc, out, err = finish(ctl)
    finally:
        os.close(master)
        sim.kill()
        sim.communicate()
    assert rc == 0, "".join(lines) + out + err
    assert "stopped (stop key)" in out
    labels = np.load(record)["label"]
    contract = parse_contract(OnnxPolicy(standin / "policy.onnx").metadata)
    task_bodies = contract.contact.task_mask().max(-1) > 0  # type: ignore[union-attr]
    assert labels[0][task_bodies].any() and not labels[-1][task_bodies].any()
