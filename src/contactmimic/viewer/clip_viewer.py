"""Kinematic clip player (``tools/show_clip.py --viewer``): scrub a clip with its object,
its keypoints and its contact labels, and switch to its far (inflated-geometry) variant."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from contactmimic.motion.clip import MotionClip, load_clip
from contactmimic.motion.far_variants import EVAL_INFLATION_M, far_clip_stem
from contactmimic.motion.fk import clip_frame_qpos
from contactmimic.robots.g1 import constants as g1
from contactmimic.robots.g1 import robot_cfg as g1_robot_cfg
from contactmimic.viewer.controls import short
from contactmimic.viewer.policy_session import WorldState
from contactmimic.viewer.server import DEFAULT_HOST, DEFAULT_PORT

if TYPE_CHECKING:
    from contactmimic.objects.parts import ObjectCfg


def clip_object(clip: MotionClip) -> ObjectCfg | None:
    from contactmimic.objects.serialize import object_from_dict

    desc = clip.metadata.get("object")
    return object_from_dict(desc) if desc else None


def build_model(clip: MotionClip) -> tuple[mujoco.MjModel, ObjectCfg | None]:
    """The robot and the clip's object (if any) in one MuJoCo model."""
    from contactmimic.sim.scene import SceneCfg, SpecEditor, compile_scene

    obj = clip_object(clip)
    editors: tuple[SpecEditor, ...] = ()
    if obj is not None:
        from contactmimic.objects.mjcf import object_editor

        editors = (object_editor(obj),)
    return compile_scene(SceneCfg(robot=g1_robot_cfg(), editors=editors)), obj


def set_frame(m: mujoco.MjModel, d: mujoco.MjData, clip: MotionClip, t: int,
              obj: ObjectCfg | None) -> None:
    """Pose robot and object at frame ``t`` of ``clip`` (kinematics only)."""
    clip_frame_qpos(m, clip, t, d.qpos)
    if obj is not None and clip.object_pose is not None:
        from contactmimic.objects.mjcf import set_object_pose

        set_object_pose(m, d, obj, clip.object_pose[t, :3], clip.object_pose[t, 3:])
    mujoco.mj_forward(m, d)


def far_variant_path(path: Path) -> Path | None:
    """The far variant the viewer shows beside ``<name>.npz``: ``<name>_far_75mm.npz`` (the
    one evaluation uses), as tools/make_clips.py writes them, else ``<name>_far.npz``."""
    if "_far" in path.stem:
        return None
    for far in (path.with_name(f"{far_clip_stem(path.stem, EVAL_INFLATION_M)}{path.suffix}"),
                path.with_name(f"{path.stem}_far{path.suffix}")):
        if far.is_file():
            return far
    return None


def labels_html(clip: MotionClip, t: int) -> str:
    """One row per contact body: its label at frame ``t`` and the parts it touches."""
    rows = []
    labels = clip.contact_labels
    for b, body in enumerate(clip.contact_body_names):
        parts = [] if labels is None else [
            p for i, p in enumerate(clip.object_part_names) if labels[t, b, i]]
        mark = ('<b style="color:#c89600">&#9679; on</b>' if parts
                else '<span style="color:#888">&#9675; off</span>')
        rows.append(f'<tr data-body="{body}" data-label="{"on" if parts else "off"}">'
                    f"<td>{short(body)}</td><td>{mark}</td><td>{', '.join(parts)}</td></tr>")
    return ('<table class="cm-label-table" style="font-size:0.8em;width:100%">'
            f'<tr><th>body</th><th>label</th><th>parts</th></tr>{"".join(rows)}</table>')


def clip_state(m: mujoco.MjModel, d: mujoco.MjData, clip: MotionClip, t: int,
               obj: ObjectCfg | None) -> WorldState:
    set_frame(m, d, clip, t, obj)
    command = clip.contact_command[t].astype(np.float32)
    n = len(command)
    return WorldState(xpos=d.xpos.copy(), xquat=d.xquat.copy(), keypoints=clip.body_pos_w[t],
                      time_step=t, num_frames=clip.num_frames, commanded=command,
                      clip_label=command, force=np.zeros(n), touching=np.zeros(n, dtype=bool))


def page_choice(frame: Any, variant: object, num_frames: int,  # Any: what the page sent
                clips: dict[str, MotionClip]) -> tuple[int, str]:
    """The frame and keypoint variant as the page set them, kept to the slider's range and
    the dropdown's choices (a page can send any value for either)."""
    try:
        t = int(frame)
    except (TypeError, ValueError, OverflowError):
        t = 0
    name = variant if isinstance(variant, str) and variant in clips else "near"
    return min(max(t, 0), num_frames - 1), name


def serve_clip(path: Path, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
               max_seconds: float | None = None) -> int:
    """Serve the clip player until interrupted (or for ``max_seconds``)."""
    from contactmimic.viewer.scene import MujocoScene, part_legend_html
    from contactmimic.viewer.server import look_camera_at, open_server, stop_server

    clips = {"near": load_clip(path, expected_joint_names=g1.JOINT_NAMES)}
    far = far_variant_path(path)
    clip = clips["near"]
    if far is not None:
        far_clip = load_clip(far, expected_joint_names=g1.JOINT_NAMES)
        if far_clip.object_pose is None and clip.object_pose is not None:
            # The far motion goes around the object, which rests where the motion starts.
            rest = np.repeat(clip.object_pose[:1], far_clip.num_frames, axis=0)
            far_clip = dataclasses.replace(far_clip, object_pose=rest)
        clips["far"] = far_clip
    m, obj = build_model(clip)
    d = mujoco.MjData(m)
    server = open_server(host, port, f"clip {path.stem}")
    scene = MujocoScene(server, m, clip.contact_body_names)
    gui = server.gui
    frame = gui.add_slider("Frame", min=0, max=clip.num_frames - 1, step=1, initial_value=0)
    playing = gui.add_checkbox("Play", initial_value=False)
    variant = gui.add_dropdown("Keypoints", tuple(clips), initial_value="near")
    status = gui.add_markdown("")
    if obj is not None:
        gui.add_html(part_legend_html(m, obj))
    table = gui.add_html("")
    look_camera_at(server, clip.root_pos[0])
    shown: tuple[int, str] | None = None
    started = time.perf_counter()
    try:
        while max_seconds is None or time.perf_counter() - started < max_seconds:
            if playing.value:  # real time: clips are at the policy rate
                frame.value = (page_choice(frame.value, "near", clip.num_frames, clips)[0]
                               + 1) % clip.num_frames
            now = page_choice(frame.value, variant.value, clip.num_frames, clips)
            if now != shown:
                shown = now
                current = clips[now[1]]
                t = min(now[0], current.num_frames - 1)
                scene.update(clip_state(m, d, current, t, obj))
                status.content = (f"t = {t / current.fps:.2f} s / {current.duration:.2f} s · "
                                  f"{current.metadata.get('variant', now[1])}")
                table.content = labels_html(current, t)
            time.sleep(1.0 / clip.fps)
    finally:
        stop_server(server)
    return 0
