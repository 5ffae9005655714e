"""The onboard-only variant (``<Task>-Onboard``): its actor reads nothing the G1 does not
measure, the numpy twin of its terms equals the env's, the existing tasks keep their
layouts, a policy trained on the CPU exports and passes ``cm-deploy-check --onboard``, and
the standard layout is refused with its terms named."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from contactmimic.deploy.contract import (
    DeployContractError,
    parse_contract,
    require_onboard,
)
from contactmimic.deploy.episode import OnnxPolicy
from contactmimic.deploy.observation import ObservationBuilder, ObservationInputs
from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.motion.clip import load_clip
from contactmimic.registry import get_task, list_tasks
from contactmimic.rl.deploy_contract import deploy_metadata, write_scene_xml
from contactmimic.rl.deploy_terms import observation_sources

REPO = Path(__file__).resolve().parents[1]
TASK = "Sit-And-Squat-Onboard"
SHIPPED = REPO / "policies" / "Sit-And-Squat"


def run(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.setdefault("WARP_CACHE_PATH", str(REPO / ".warp_cache"))
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_every_contact_motion_has_an_onboard_variant() -> None:
    names = {t.name for t in list_tasks()}
    motions = [n.removesuffix("-No-Aug") for n in names if n.endswith("-No-Aug")]
    assert len(motions) == 12  # eleven motions and Contact-Clip
    assert all(f"{m}-Onboard" in names for m in motions)
    assert get_task(TASK).info["variant"] == "onboard"


def test_onboard_actor_needs_no_estimate_and_the_critic_keeps_its_inputs() -> None:
    spec = get_task(TASK)
    cfg = spec.env_cfg()
    standard = get_task("Sit-And-Squat").env_cfg()
    assert list(cfg.observations["critic"].terms) == list(standard.observations["critic"].terms)
    env = ManagerBasedRLEnv(cfg, num_envs=1, device="cpu")
    try:
        contract = parse_contract(deploy_metadata(env, TASK))
    finally:
        env.close()
    require_onboard(contract)
    sources = {s for t in contract.terms for s in t.sources}
    assert sources == {"encoder", "imu", "reference", "command"}
    actor = cfg.observations["actor"].terms
    assert observation_sources(actor["keypoints_anchor_b"].func) == (
        "reference", "imu", "encoder")
    assert "estimate" in observation_sources(
        standard.observations["actor"].terms["keypoints_b"].func)


def test_the_standard_layout_is_refused_with_its_terms_named() -> None:
    contract = parse_contract(OnnxPolicy(SHIPPED / "policy.onnx").metadata)
    with pytest.raises(DeployContractError) as err:
        require_onboard(contract)
    message = str(err.value)
    assert "keypoints_b (reference_keypoints_b)" in message
    assert "motion_anchor_ori_b (reference_anchor_ori_b)" in message
    assert "-Onboard" in message and "\n" not in message


def _copy_world(env: ManagerBasedRLEnv, w: int, model: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(model)
    d.qpos[:] = env.sim.qpos[w].numpy()
    d.qvel[:] = env.sim.qvel[w].numpy()
    mujoco.mj_forward(model, d)
    return d


def test_numpy_onboard_terms_equal_the_env_s(tmp_path: Path) -> None:
    """Term by term, two worlds started with different headings, over random steps: the
    numpy builder (one per world, as a controller keeps one) gives the env's values."""
    torch.manual_seed(0)
    cfg = get_task(TASK).env_cfg()
    cfg.events = {}
    cfg.observations["actor"].enable_corruption = False
    env = ManagerBasedRLEnv(cfg, num_envs=2, device="cpu")
    try:
        contract = parse_contract(deploy_metadata(env, TASK))
        model = mujoco.MjModel.from_xml_path(str(write_scene_xml(env, tmp_path / "scene.xml")))
        clip = load_clip(REPO / contract.clip)
        builders = [ObservationBuilder(contract, model, clip) for _ in range(2)]
        env.reset()
        cmd = env.command_manager.get_term("motion")
        terms = env.observation_manager.terms["actor"]
        gen = torch.Generator().manual_seed(3)
        for step in range(5):
            if step:
                env.step(0.3 * torch.randn(2, 29, generator=gen))
            actor_obs = env.observation_manager.compute_group("actor")
            for w in range(2):
                if int(env.episode_length_buf[w]) == 0:
                    builders[w].start_episode()
                inputs = ObservationInputs(_copy_world(env, w, model), int(cmd.time_steps[w]),
                                           env.action_manager.action[w].numpy(),
                                           cmd.contact_command[w].numpy())
                np.testing.assert_allclose(builders[w].build(inputs)[0], actor_obs[w].numpy(),
                                           atol=1e-5, rtol=0, err_msg=f"world {w} step {step}")
                for spec, term in zip(contract.terms, terms, strict=True):
                    if spec.kind.endswith(("_start_b", "_anchor_b")):
                        want = term(env).reshape(2, -1)[w].numpy()
                        np.testing.assert_allclose(builders[w].term(spec.kind, inputs), want,
                                                   atol=1e-5, rtol=0, err_msg=spec.name)
    finally:
        env.close()


def test_onboard_variant_trains_exports_and_passes_the_onboard_check(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    proc = run("contactmimic.cli.train", "--task", TASK, "--num-envs", "8", "--max-iterations",
               "2", "--device", "cpu", "--log-dir", str(logs))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (run_json,) = logs.rglob("run.json")
    policy = tmp_path / "policy" / "policy.onnx"
    proc = run("contactmimic.cli.play", "--checkpoint", str(run_json.parent / "model_1.pt"),
               "--device", "cpu", "--num-envs", "1", "--steps", "1",
               "--export-onnx", str(policy))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    proc = run("contactmimic.cli.deploy_check", "--onnx", str(policy), "--onboard",
               "--max-steps", "10", "--contact", "clip", "--quiet")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert (policy.parent / "deploy" / "deploy.md").is_file()


def test_the_onboard_check_refuses_the_shipped_standard_policy() -> None:
    proc = run("contactmimic.cli.deploy_check", "--policy", str(SHIPPED), "--onboard",
               "--max-steps", "1", "--quiet")
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "keypoints_b (reference_keypoints_b)" in lines[0]
