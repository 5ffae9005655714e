"""Start the web server and run the viewer loops.

The server binds 127.0.0.1 unless told otherwise (``--host 0.0.0.0`` exposes it; viser's
own default would be every interface) and takes no file paths or code from the page: every
control maps to a fixed action on the running session, and the values a page sends are
clamped to the control's range before use. Clients may come and go, or drop mid-message;
the loop does not depend on any of them.
"""

from __future__ import annotations

import errno
import math
import socket
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from contactmimic.errors import ContactMimicError

if TYPE_CHECKING:
    import viser

    from contactmimic.viewer.policy_session import PolicySession

DEFAULT_HOST = "127.0.0.1"
"""Where the viewers listen unless ``--host`` says otherwise: this machine only."""

DEFAULT_PORT = 8080


def check_port_free(host: str, port: int) -> None:
    """One clear error line when another program listens on ``port`` (viser itself would
    silently move to the next free port, and the printed URL would be wrong)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        # Same option as the server's own socket, so a port in TIME_WAIT counts as free.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise ContactMimicError(
                    f"port {port} on {host} is already in use (another viewer?); pass "
                    "--port with a free port") from exc
            raise ContactMimicError(f"cannot listen on {host}:{port}: {exc.strerror}") from exc


def page_url(host: str, port: int) -> str:
    shown = socket.gethostname() if host in ("0.0.0.0", "::") else host
    return f"http://{shown}:{port}"


def open_server(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                title: str = "viewer") -> Any:  # Any: viser types its gui values read-only
    """A running viser server on exactly ``host:port``; prints the page's URL."""
    check_port_free(host, port)
    import viser

    from contactmimic.utils.runtime import quiet_stdout

    with quiet_stdout():  # viser's own banner; the one URL line below is ours
        server = viser.ViserServer(host=host, port=port, label=title, verbose=False)
    if server.get_port() != port:  # lost a race for the port after the check
        stop_server(server)
        raise ContactMimicError(f"port {port} on {host} is already in use; pass --port "
                                "with a free port")
    server.gui.configure_theme(control_width="large", dark_mode=False)
    print(f"viewer: {page_url(host, port)} (Ctrl-C stops it)", flush=True)
    return server


def serve_policy(session: PolicySession, title: str, host: str = DEFAULT_HOST,
                 port: int = DEFAULT_PORT, max_steps: int | None = None,
                 stop: threading.Event | None = None) -> int:
    """``cm-play --viewer``: play a ``PolicySession`` (``viewer/policy_session.py``, e.g.
    ``PolicySession.from_checkpoint``) until interrupted, for ``max_steps`` steps, or until
    ``stop`` is set."""
    from contactmimic.viewer.controls import PolicyControls
    from contactmimic.viewer.scene import MujocoScene, part_legend_html

    env = session.env
    server = open_server(host, port, title)
    scene = MujocoScene(server, env.mj_model, session.contact_bodies)
    legend = "".join(part_legend_html(env.mj_model, o) for o in env.cfg.scene.objects.values())
    controls = PolicyControls(server, session, legend)
    rate = StepRate()
    state = session.state()
    look_camera_at(server, state.xpos[env.robot.root_body_id])
    scene.update(state)
    controls.show(state, 0.0)
    due = time.perf_counter()
    try:
        while ((max_steps is None or session.steps < max_steps)
               and not (stop is not None and stop.is_set())):
            changed = controls.run_pending()
            if controls.take_step():
                session.step()
                changed = True
                rate.tick()
                # Real time times the speed; a slow machine runs as fast as it can instead
                # of piling up a backlog it would then rush through.
                speed = speed_factor(controls.speed.value)
                due = max(due + env.step_dt / speed, time.perf_counter() - 0.1)
            else:
                due = time.perf_counter() + 0.02
            if changed:
                state = session.state()
                scene.update(state, show_keypoints=controls.show_keypoints.value)
                controls.show(state, rate.value)
            time.sleep(max(0.0, due - time.perf_counter()))
    finally:
        stop_server(server)
    return 0


def speed_factor(value: Any) -> float:  # Any: what the page sent
    """The speed slider's value as the page sent it, within the slider's range (a page can
    send any number, and change the slider's own bounds: 0 would divide by zero and stop
    the loop)."""
    from contactmimic.viewer.controls import SPEED_RANGE

    try:
        speed = float(value)
    except (TypeError, ValueError):
        return 1.0
    return min(max(speed, SPEED_RANGE[0]), SPEED_RANGE[1]) if math.isfinite(speed) else 1.0


def stop_server(server: viser.ViserServer) -> None:
    from contactmimic.utils.runtime import quiet_stdout

    with quiet_stdout():  # viser announces it
        server.stop()


def look_camera_at(server: viser.ViserServer, target: np.ndarray) -> None:
    """Where a new page's camera starts: the robot and its object, from the front left."""
    server.initial_camera.look_at = target - np.array([0.0, 0.0, 0.2])
    server.initial_camera.position = target + np.array([1.8, -2.6, 0.8])


class StepRate:
    """Steps per second over the last second or so."""

    def __init__(self) -> None:
        self.times: list[float] = []

    def tick(self) -> None:
        now = time.perf_counter()
        self.times = [t for t in self.times if now - t < 1.0] + [now]

    @property
    def value(self) -> float:
        if len(self.times) < 2:
            return 0.0
        return (len(self.times) - 1) / max(self.times[-1] - self.times[0], 1e-6)
