"""The live viewer without a browser: the contact toggle reaches the policy's observation
for exactly the toggled body from the next step on; near/far and object switches; the
tracking-only case; the port check; the page's widgets build on a real server; serving
safely (this machine only by default, page values clamped, a client dropping mid-stream)."""

from __future__ import annotations

import base64
import os
import socket
import struct
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import torch

from contactmimic.envs.rl_env import ManagerBasedRLEnv
from contactmimic.errors import ContactMimicError
from contactmimic.registry import get_task
from contactmimic.rl.policy_loader import env_cfg_for_run
from contactmimic.viewer.policy_session import VIEWER_SETTINGS, PolicySession
from contactmimic.viewer.server import check_port_free, stop_server


def one_world_env(task: str) -> ManagerBasedRLEnv:
    """The env cm-play --viewer builds for a run of ``task`` with no recorded overrides."""
    cfg = env_cfg_for_run(get_task(task), {"task": task}, VIEWER_SETTINGS)
    assert not any(g.enable_corruption for g in cfg.observations.values())
    assert all(e.mode != "interval" for e in cfg.events.values())
    return ManagerBasedRLEnv(cfg, num_envs=VIEWER_SETTINGS.num_envs, device="cpu")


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
    # Same time step, the rows of the 7.5 cm far variant in the stacked reference (whose
    # first frames equal the near clip's: both start standing).
    far = s.command.eval_far_index
    assert s.command.far_inflations_m[far - 1] == pytest.approx(0.075)
    assert int(s.command.clip_index[0]) == far and int(s.command.time_steps[0]) == t
    assert int(s.command.frame[0]) == far * s.command.num_frames + t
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
        (table,) = env.scene.objects.values()
        legend = part_legend_html(env.mj_model, table.cfg)
        assert all(part in legend for part in table.part_names)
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
    assert far_variant_path(clips / "kick_chair.npz") == clips / "kick_chair_far_75mm.npz"
    clip = load_clip(near)
    on = int(clip.contact_command[:, 0].argmax())
    assert 'data-body="pelvis" data-label="on"' in labels_html(clip, on)
    assert 'data-body="pelvis" data-label="off"' in labels_html(clip, 0)
    port = _free_port()
    assert serve_clip(clips / "kick_chair.npz", "127.0.0.1", port, max_seconds=0.5) == 0
    assert capsys.readouterr().out.startswith(f"viewer: http://127.0.0.1:{port}")


def _listening_addresses(port: int) -> list[str]:
    """The local addresses of this machine's sockets listening on TCP ``port``, as
    ``/proc/net/tcp{,6}`` lists them (hex, as the kernel writes them)."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.rsplit(":", 1)
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                found.append(address)
    return found


def test_viewers_listen_on_this_machine_only_by_default(
        capsys: pytest.CaptureFixture[str]) -> None:
    import inspect

    from contactmimic.cli.play import build_parser
    from contactmimic.viewer.clip_viewer import serve_clip
    from contactmimic.viewer.server import DEFAULT_HOST, open_server, serve_policy

    assert DEFAULT_HOST == "127.0.0.1"
    assert build_parser().parse_args(["--viewer"]).host == "127.0.0.1"
    for serve in (serve_policy, serve_clip, open_server):
        assert inspect.signature(serve).parameters["host"].default == "127.0.0.1"
    port = _free_port()
    server = open_server(port=port)  # every default but the port
    try:
        assert server.get_host() == "127.0.0.1"
        if os.path.exists("/proc/net/tcp"):
            # The socket itself: bound to loopback (7F000001, little-endian), not to every
            # interface (00000000, or :: in tcp6).
            assert _listening_addresses(port) == ["0100007F"], _listening_addresses(port)
    finally:
        stop_server(server)
    assert capsys.readouterr().out.strip() == f"viewer: http://127.0.0.1:{port} (Ctrl-C stops it)"


def test_values_a_page_sends_are_kept_to_the_controls_range() -> None:
    """A page can send any value for a widget (viser checks no range nor choice)."""
    from contactmimic.viewer.clip_viewer import page_choice
    from contactmimic.viewer.controls import SPEED_RANGE
    from contactmimic.viewer.server import speed_factor

    assert speed_factor(0.5) == 0.5
    assert speed_factor(0.0) == SPEED_RANGE[0] and speed_factor(-3) == SPEED_RANGE[0]
    assert speed_factor(1e9) == SPEED_RANGE[1]
    assert speed_factor(float("nan")) == 1.0 and speed_factor("fast") == 1.0
    clips: dict[str, Any] = {"near": None, "far": None}
    assert page_choice(3, "far", 10, clips) == (3, "far")
    assert page_choice(-5, "../../etc/passwd", 10, clips) == (0, "near")
    assert page_choice(10**12, None, 10, clips) == (9, "near")
    assert page_choice(float("inf"), "far", 10, clips) == (0, "far")


CAMERA = {"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0),
          "position": (2.0, -2.0, 1.0), "fov": 1.0, "near": 0.01, "far": 100.0,
          "image_height": 480, "image_width": 640, "look_at": (0.0, 0.0, 0.8),
          "up_direction": (0.0, 0.0, 1.0)}
"""What a page sends first (viser counts a client as connected from its first camera)."""


def _masked_frame(payload: bytes) -> bytes:
    """One binary websocket frame as a client sends it (RFC 6455: masked)."""
    mask = os.urandom(4)
    n = len(payload)
    length = bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack("!H", n)
    return b"\x82" + length + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


def _drop_mid_stream(port: int, protocol: str) -> socket.socket:
    """A page's websocket, opened by hand: the handshake, its camera, and the start of what
    the server streams to it. The caller then drops it without a close frame."""
    import msgspec

    raw = socket.create_connection(("127.0.0.1", port), timeout=10)
    key = base64.b64encode(os.urandom(16)).decode()
    raw.sendall((f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                 f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                 f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {protocol}\r\n"
                 "\r\n").encode())
    received = b""
    while b"\r\n\r\n" not in received:
        received += raw.recv(4096)
    assert received.startswith(b"HTTP/1.1 101"), received[:200]
    raw.sendall(_masked_frame(msgspec.msgpack.encode(CAMERA)))
    body = received.split(b"\r\n\r\n", 1)[1]
    while len(body) < 64:  # into the first message (the scene), not at a frame boundary
        body += raw.recv(64)
    return raw


def _reset(raw: socket.socket) -> None:
    """Close with an RST and no close frame: a killed browser, a closed laptop lid."""
    raw.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    raw.close()


def _wait_for(condition: Callable[[], bool], what: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def test_a_client_dropping_mid_stream_does_not_stop_the_server(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import viser
    from websockets.sync.client import connect
    from websockets.typing import Subprotocol

    steps: list[int] = []
    step = PolicySession.step

    def counted(self: PolicySession) -> bool:
        done = step(self)
        steps.append(self.steps)
        return done

    monkeypatch.setattr(PolicySession, "step", counted)
    import contactmimic.viewer.server as server_module

    servers: list[Any] = []
    open_server = server_module.open_server

    def kept(*args: Any, **kwargs: Any) -> Any:
        servers.append(open_server(*args, **kwargs))
        return servers[-1]

    monkeypatch.setattr(server_module, "open_server", kept)
    env = one_world_env("Track-Stand-Squat")
    port = _free_port()
    stop = threading.Event()
    result: list[int] = []
    loop = threading.Thread(target=lambda: result.append(
        server_module.serve_policy(PolicySession(env, zero_policy(env)), "test", port=port,
                                   stop=stop)),
        daemon=True)
    loop.start()
    protocol = Subprotocol(f"viser-v{viser.__version__}")
    try:
        _wait_for(lambda: len(steps) >= 2, "the first steps")
        page = _drop_mid_stream(port, protocol)
        _wait_for(lambda: len(servers[0].get_clients()) == 1, "the page to connect", 10.0)
        _reset(page)
        _wait_for(lambda: not servers[0].get_clients(), "the server to see it gone", 10.0)
        dropped_at = len(steps)
        _wait_for(lambda: len(steps) >= dropped_at + 10, "steps after the drop", 30.0)
        assert loop.is_alive()
        with connect(f"ws://127.0.0.1:{port}", subprotocols=[protocol],
                     open_timeout=10) as client:
            import msgspec

            client.send(msgspec.msgpack.encode(CAMERA))
            assert len(client.recv(timeout=10)) > 0  # the scene, streamed to the new page
            _wait_for(lambda: len(servers[0].get_clients()) == 1, "the second page", 10.0)
            connected_at = len(steps)
            _wait_for(lambda: len(steps) >= connected_at + 10, "steps with a second page", 30.0)
    finally:
        stop.set()
        loop.join(timeout=30)
    assert not loop.is_alive() and result == [0]
