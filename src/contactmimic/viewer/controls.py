"""The page's side panel for a policy session: playback, keypoints and object, and the
per-body contact command with its indicator table and live force plot.

GUI callbacks run on viser's thread; anything that touches the env is queued
(``pending``) and run by the loop that steps it (``server.py``), between two steps.
"""

from __future__ import annotations

import queue
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from contactmimic.viewer.policy_session import PolicySession, WorldState

PLOT_SECONDS = 4.0
PALETTE = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2")
SPEED_RANGE = (0.1, 2.0)
"""Playback speed, times real time (the server clamps what a page sends to this)."""
MODE_TEXT = {"clip": "follows clip", "on": "forced on", "off": "forced off"}


def short(body: str) -> str:
    return body.removesuffix("_link")


def indicator_html(session: PolicySession, state: WorldState) -> str:
    """One row per contact body: its mode, the command the policy sees (touch / free), the
    clip's label, and the actual contact with its force."""
    rows = []
    arrays = (state.commanded, state.clip_label, state.touching, state.force)
    for i, body in enumerate(session.contact_bodies):  # none for a tracking task
        commanded, clip_label, touching, force = (_at(a, i) for a in arrays)
        on, clip_on = commanded > 0.5, clip_label > 0.5
        command = ('<b style="color:#c89600">&#9679; touch</b>' if on
                   else '<span style="color:#888">&#9675; free</span>')
        mark = ('<span style="color:#d62728">&#9679;' if touching
                else '<span style="color:#888">&#9675;')
        actual = f"{mark} {force:.0f} N</span>"
        rows.append(
            f'<tr data-body="{body}" data-command="{"touch" if on else "free"}">'
            f"<td>{short(body)}</td><td>{MODE_TEXT[session.modes[body]]}</td>"
            f"<td>{command}</td><td>{'on' if clip_on else 'off'}</td><td>{actual}</td></tr>")
    head = ("<tr><th>body</th><th>mode</th><th>command</th><th>clip</th>"
            "<th>contact</th></tr>")
    return (f'<table class="cm-contact-table" style="font-size:0.8em;width:100%">{head}'
            f'{"".join(rows)}</table>')


def _at(values: np.ndarray | None, i: int) -> float:
    """Entry ``i`` of a per-body array of a contact task's ``WorldState``."""
    if values is None:
        raise ValueError("a world state with contact bodies carries their arrays")
    return float(values[i])


class PolicyControls:
    # Any: viser's
    def __init__(self, server: Any, session: PolicySession, legend_html: str = "") -> None:
        self.session = session
        self.pending: queue.Queue[Callable[[], None]] = queue.Queue()
        self.playing = True
        self.steps_requested = 0
        gui = server.gui
        with gui.add_folder("Playback"):
            self.play_button = gui.add_button("Pause")
            self.play_button.on_click(lambda _: self._toggle_play())
            step = gui.add_button("Step")
            step.on_click(lambda _: self._request_step())
            restart = gui.add_button("Restart")
            restart.on_click(lambda _: self.pending.put(session.restart))
            self.speed = gui.add_slider("Speed", min=SPEED_RANGE[0], max=SPEED_RANGE[1], step=0.1,
                                        initial_value=1.0)
            self.status = gui.add_markdown("")
        with gui.add_folder("Keypoints and object"):
            self.show_keypoints = gui.add_checkbox("Show keypoints", initial_value=True)
            self.show_keypoints.on_update(lambda _: self.pending.put(lambda: None))  # redraw
            self.far = gui.add_checkbox("Far keypoints", initial_value=False,
                                        disabled=not session.has_far)
            self.object_present = gui.add_checkbox("Object present", initial_value=True,
                                                   disabled=not session.has_contacts)
            self.far.on_update(lambda _: self.pending.put(self._apply_trajectory))
            self.object_present.on_update(lambda _: self.pending.put(self._apply_trajectory))
            if legend_html:
                gui.add_html(legend_html)
        self.body_buttons: dict[str, Any] = {}
        self.indicator = None
        self.plot = None
        if session.has_contacts:
            self._add_contact_panel(gui)

    # ------------------------------------------------------------------ contact panel
    def _add_contact_panel(self, gui: Any) -> None:  # Any: viser's gui
        session = self.session
        with gui.add_folder("Contact command"):
            gui.add_markdown("Click a body to cycle its command: clip → on → off.")
            for body in session.contact_bodies:
                button = gui.add_button(self._body_label(body))
                button.on_click(lambda _, b=body: self.pending.put(lambda: self._cycle(b)))
                self.body_buttons[body] = button
            everyone = gui.add_button_group("All bodies", ("all on", "all off", "follow clip"))
            everyone.on_click(lambda event: self.pending.put(
                lambda: self._set_all(event.target.value)))
            self.indicator = gui.add_html("")
        steps = max(2, round(PLOT_SECONDS / session.env.step_dt))
        self.history: deque[np.ndarray] = deque(maxlen=steps)
        series: list[dict[str, Any]] = [{"label": "t (s)"}]
        for i, body in enumerate(session.contact_bodies):
            color = PALETTE[i % len(PALETTE)]
            series.append({"label": f"{short(body)} |F| (N)", "stroke": color, "width": 2,
                           "scale": "N"})
            series.append({"label": f"{short(body)} command", "stroke": color, "width": 1,
                           "dash": [6, 4], "scale": "label"})
        self._series = tuple(series)
        with gui.add_folder("Contact force"):
            self.plot = gui.add_uplot(
                data=tuple(np.zeros(1) for _ in series), series=self._series,
                scales={"x": {"time": False}, "N": {"auto": True},
                        "label": {"auto": False, "range": (0.0, 1.2)}},
                axes=({}, {"scale": "N", "label": "N"}, {"scale": "label", "side": 1}),
                aspect=1.6)

    def _body_label(self, body: str) -> str:
        return f"{short(body)}: {self.session.modes[body]}"

    def _cycle(self, body: str) -> None:
        self.session.set_contact(body, self.session.next_mode(body))
        self._announce()

    def _set_all(self, choice: str) -> None:
        self.session.set_all_contacts({"all on": "on", "all off": "off"}.get(choice, "clip"))
        self._announce()

    def _announce(self) -> None:
        """Relabel the buttons and log the command the policy will see next step."""
        for body, button in self.body_buttons.items():
            button.label = self._body_label(body)
        pairs = zip(self.session.contact_bodies, self.session.contact_command, strict=True)
        modes = ", ".join(f"{b}={self.session.modes[b]}" for b in self.session.contact_bodies)
        print(f"contact command: {' '.join(f'{b}={v:.0f}' for b, v in pairs)} ({modes})",
              flush=True)

    # ------------------------------------------------------------------ playback
    def _toggle_play(self) -> None:
        self.playing = not self.playing
        self.play_button.label = "Pause" if self.playing else "Play"

    def _request_step(self) -> None:
        self.steps_requested += 1

    def take_step(self) -> bool:
        """Whether the loop should step now: playing, or a Step click is waiting."""
        if self.playing:
            return True
        if self.steps_requested:
            self.steps_requested -= 1
            return True
        return False

    def _apply_trajectory(self) -> None:
        self.session.set_trajectory(far=bool(self.far.value),
                                    removed=not self.object_present.value)

    def run_pending(self) -> bool:
        """Run the queued GUI events on this (the stepping) thread; True if any ran."""
        ran = False
        while True:
            try:
                event = self.pending.get_nowait()
            except queue.Empty:
                return ran
            event()
            ran = True

    # ------------------------------------------------------------------ display
    def show(self, state: WorldState, steps_per_s: float) -> None:
        dt = self.session.env.step_dt
        self.status.content = (
            f"t = {state.time_step * dt:.2f} s / {(state.num_frames - 1) * dt:.2f} s · "
            f"{steps_per_s:.1f} steps/s (real time: {1.0 / dt:.0f})")
        if self.indicator is None or state.commanded is None:
            return
        self.indicator.content = indicator_html(self.session, state)
        row = [self.session.steps * dt]  # increasing through restarts, as uPlot needs
        for i in range(len(self.session.contact_bodies)):
            row += [float(state.force[i]), float(state.commanded[i])]
        self.history.append(np.array(row))
        data = np.stack(self.history, axis=1)
        self.plot.data = tuple(data[k] for k in range(data.shape[0]))
