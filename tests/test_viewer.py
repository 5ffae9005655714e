"""The live viewer without a browser: the contact toggle reaches the policy's observation
for exactly the toggled body from the next step on; near/far and object switches; the
tracking-only case; the port check; the page's widgets build on a real server."""

from __future__ import annotations

import socket
from typing import Any

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ContactMimicError
from contactmimic.registry import get_task
from contactmimic.viewer.policy_session import PolicySession
from contactmimic.viewer.server import check_port_free, stop_server


def one_world_env(task: str) -> ManagerBasedRLEnv:
    cfg = get_task(task).env_cfg()
    for group in cfg.observations.values():  # as cm-play --viewer builds it
        group.enable_corruption = False
    cfg.events = {k: v for k, v in cfg.events.items() if v.mode != "interval"}
    return ManagerBasedRLEnv(cfg, num_envs=1, device="cpu")


def zero_policy(env: ManagerBasedRLEnv) -> Any:
    return lambda obs: torch.zeros(1, env.num_actions)


def session(env: ManagerBasedRLEnv) -> PolicySession:
    torch.manual_seed(0)  # the reset's draws, so two sessions start alike
    return PolicySession(env, zero_policy(env))


def actor_columns(env: ManagerBasedRLEnv, term: str) -> slice:
    start = 0
    for name, width in env.observation_manager.describe()["actor"]:
        if name == term:
            return slice(start, start + width)
        start += width
    raise KeyError(term)


TOGGLED = "left_wrist_yaw_link"


@pytest.fixture(scope="module")
def sit_pair() -> tuple[PolicySession, PolicySession]:
    """Two Sit-On-Table worlds (three task bodies: pelvis and both wrists) in lockstep:
    same start, same zero actions."""
    a, b = one_world_env("Sit-On-Table"), one_world_env("Sit-On-Table")
    return session(a), session(b)


def test_toggle_changes_the_observation_of_exactly_that_body_from_the_next_step(
        sit_pair: tuple[PolicySession, PolicySession]) -> None:
    toggled, control = sit_pair
    for _ in range(2):
        toggled.step()
        control.step()
    before = toggled.obs["actor"].clone()
    torch.testing.assert_close(before, control.obs["actor"], rtol=0, atol=0)
    cols = actor_columns(toggled.env, "contact_command")
    body = toggled.command.body_names.index(TOGGLED)
    assert before[0, cols].max() == 0.0  # standing at the start: the clip says no contact

    toggled.set_contact(TOGGLED, "on")
    # This step's observation was already given to the policy; it does not change.
    torch.testing.assert_close(toggled.obs["actor"], before, rtol=0, atol=0)
    for _ in range(2):  # the next step and the one after
        toggled.step()
        control.step()
        diff = (toggled.obs["actor"] - control.obs["actor"])[0]
        changed = torch.nonzero(diff).flatten().tolist()
        assert changed == [cols.start + body], changed
        assert toggled.obs["actor"][0, cols][body] == 1.0

    toggled.set_contact(TOGGLED, "clip")
    toggled.step()
    control.step()
    torch.testing.assert_close(toggled.obs["actor"][0, cols], control.obs["actor"][0, cols])


def test_contact_modes_and_errors(sit_pair: tuple[PolicySession, PolicySession]) -> None:
    s = sit_pair[0]
    assert s.contact_bodies == ("pelvis", "left_wrist_yaw_link", "right_wrist_yaw_link")
    assert s.modes_for("pelvis") == ("clip", "on", "off")
    assert s.next_mode("pelvis") == "on"
    with pytest.raises(ContactMimicError, match="unknown contact body 'nose'"):
        s.set_contact("nose", "on")
    s.set_all_contacts("on")
    assert s.contact_command.tolist() == [1.0, 1.0, 1.0]
    s.set_all_contacts("off")
    assert s.contact_command.tolist() == [0.0, 0.0, 0.0] and set(s.modes.values()) == {"off"}
    state = s.state()
    assert state.clip_label is not None and state.force is not None
    s.set_all_contacts("clip")
    assert set(s.modes.values()) == {"clip"}


def test_far_keypoints_and_object_removal_keep_the_robot_where_it_is() -> None:
    s = session(one_world_env("Lean-Backrest-I"))
    assert s.has_far and "pelvis" in s.contact_bodies and s.modes_for("pelvis") == ("clip", "off")
    for _ in range(3):
        s.step()
    qpos = s.env.robot.joint_pos.clone()
    t = int(s.command.time_steps[0])
    s.set_trajectory(far=True, removed=False)
    # Same time step, the far clip's rows of the reference (whose first frames equal the
    # near clip's: both start standing).
    assert int(s.command.clip_index[0]) == 1 and int(s.command.time_steps[0]) == t
    assert int(s.command.frame[0]) == s.command.num_frames + t
    torch.testing.assert_close(s.env.robot.joint_pos, qpos)
    s.set_trajectory(far=False, removed=True)
    obj_pos = s.command.object_pose_w[0][0]
    assert bool(s.command.removed[0]) and float(obj_pos.norm()) > 5.0  # parked out of reach
    s.set_all_contacts("on")  # a removed object: the forced labels are on all the same
    assert s.contact_command[list(s.contact_bodies).index("torso_link")] == 1.0
    s.set_all_contacts("clip")
    s.set_trajectory(far=False, removed=False)
    assert float(s.command.object_pose_w[0][0].norm()) < 5.0
    s.restart()
    assert int(s.command.time_steps[0]) == 0 and not bool(s.command.removed[0])


def test_tracking_task_has_no_contact_panel() -> None:
    env = one_world_env("Track-Stand-Squat")
    s = session(env)
    assert s.contact_bodies == () and not s.has_far
    s.step()
    state = s.state()
    assert state.commanded is None and state.keypoints.shape[1] == 3
    s.restart()
    assert int(s.command.time_steps[0]) == 0
    server, _ = _server()
    try:
        from contactmimic.viewer.controls import PolicyControls
        from contactmimic.viewer.scene import MujocoScene

        scene = MujocoScene(server, env.mj_model, s.contact_bodies)
        controls = PolicyControls(server, s)
        assert controls.indicator is None and controls.plot is None
        scene.update(state)
        controls.show(state, 5.0)
        assert "steps/s" in controls.status.content
    finally:
        stop_server(server)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _server() -> tuple[Any, int]:
    from contactmimic.viewer.server import open_server

    port = _free_port()
    return open_server("127.0.0.1", port, "test"), port


def test_contact_panel_builds_and_shows_the_command(
        sit_pair: tuple[PolicySession, PolicySession]) -> None:
    from contactmimic.viewer.controls import PolicyControls
    from contactmimic.viewer.scene import MujocoScene, part_legend_html

    s = sit_pair[0]
    env = s.env
    server, _ = _server()
    try:
        scene = MujocoScene(server, env.mj_model, s.contact_bodies)
        legend = part_legend_html(env.mj_model, env.cfg.object)
        assert all(part in legend for part in env.cfg.object.part_names)
        controls = PolicyControls(server, s, legend)
        controls._cycle("pelvis")  # what a click on the pelvis button queues
        state = s.state()
        scene.update(state)
        controls.show(state, 5.0)
        assert controls.body_buttons["pelvis"].label == "pelvis: on"
        assert 'data-body="pelvis" data-command="touch"' in controls.indicator.content
        assert scene.commanded[0].visible
        s.set_all_contacts("clip")
    finally:
        stop_server(server)


def test_port_in_use_is_one_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ContactMimicError, match=f"port {port} on 127.0.0.1 is already in use"):
            check_port_free("127.0.0.1", port)
    server, port = _server()
    stop_server(server)
    assert capsys.readouterr().out.strip() == f"viewer: http://127.0.0.1:{port} (Ctrl-C stops it)"


def test_clip_viewer_serves_a_clip_with_its_far_variant(
        capsys: pytest.CaptureFixture[str]) -> None:
    from pathlib import Path

    from contactmimic.motion.clip import load_clip
    from contactmimic.viewer.clip_viewer import far_variant_path, labels_html, serve_clip

    clips = Path(__file__).resolve().parents[1] / "data" / "humoto_clips"
    near = clips / "sit_and_squat.npz"
    assert far_variant_path(near) is None
    assert far_variant_path(clips / "kick_chair.npz") == clips / "kick_chair_far.npz"
    clip = load_clip(near)
    on = int(clip.contact_command[:, 0].argmax())
    assert 'data-body="pelvis" data-label="on"' in labels_html(clip, on)
    assert 'data-body="pelvis" data-label="off"' in labels_html(clip, 0)
    port = _free_port()
    assert serve_clip(clips / "kick_chair.npz", "127.0.0.1", port, max_seconds=0.5) == 0
    assert capsys.readouterr().out.startswith(f"viewer: http://127.0.0.1:{port}")
