"""What the deploy check reads before MuJoCo is imported: the policy's files (the ONNX file,
its metadata, the scene and clip beside it), the label schedule of ``--contact`` /
``--toggle``, and the check that each toggle falls inside the run, so that these argument
errors answer at once (numpy and onnxruntime only)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.motion.clip import load_clip, resolve_clip_path

LABEL_MODES = ("clip", "on", "off")
"""``clip``: the clip's labels (cm-eval's near + on); ``off``: the task pairs off (near +
off); ``on``: the task pairs forced on in every frame, all else off (cm-play's toggle)."""


class OnnxPolicy:
    """``policy.onnx`` under onnxruntime: (1, n) float32 observation -> (J,) actions."""

    def __init__(self, path: Path) -> None:
        import onnxruntime as ort

        try:
            self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception kinds
            raise ContactMimicError(f"{path} is not a loadable ONNX model "
                                    f"({str(exc).splitlines()[0]}); re-export the policy") from exc
        meta = self.session.get_modelmeta().custom_metadata_map
        self.metadata: dict[str, str] = dict(meta)
        self.input = self.session.get_inputs()[0].name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self.session.run(None, {self.input: obs})[0], dtype=np.float64)[0]


@dataclass(frozen=True)
class LabelSchedule:
    """The label mode from the start, then ``toggles``: (time s, mode) switches."""

    mode: str = "clip"
    toggles: tuple[tuple[float, str], ...] = ()

    def __post_init__(self) -> None:
        for m in (self.mode, *(m for _, m in self.toggles)):
            if m not in LABEL_MODES:
                raise ContactMimicError(f"label mode '{m}' is not one of {', '.join(LABEL_MODES)}")

    def mode_at(self, t: float) -> str:
        mode = self.mode
        for when, m in sorted(self.toggles):
            if t + 1e-9 >= when:
                mode = m
        return mode

    def describe(self) -> str:
        return self.mode + "".join(f", {m} from {t:g} s" for t, m in sorted(self.toggles))


def parse_toggle(text: str) -> tuple[float, str]:
    """``3.0:off`` -> (3.0, 'off')."""
    when, _, mode = text.partition(":")
    try:
        t = float(when)
    except ValueError:
        t = -1.0
    if t < 0 or mode not in LABEL_MODES:
        raise ContactMimicError(f"toggle '{text}' is not TIME:MODE with TIME >= 0 s and MODE "
                                f"one of {', '.join(LABEL_MODES)} (e.g. 3.0:off)")
    return t, mode


def check_toggles(toggles: Sequence[tuple[float, str]], steps: int, control_dt: float,
                  clip_steps: int) -> None:
    """One error line for a toggle that no step of the run reaches: past the clip's end
    (``clip_steps`` control steps of ``control_dt``), or past the ``steps`` a --max-steps
    cap leaves."""
    for t, mode in toggles:
        if t <= (steps - 1) * control_dt + 1e-9:
            continue
        clip_s, last_s = clip_steps * control_dt, (steps - 1) * control_dt
        if steps >= clip_steps:
            raise ContactMimicError(
                f"toggle {t:g}:{mode} is past the clip's end: the clip is {clip_s:.2f} s long "
                f"({clip_steps} steps at {1.0 / control_dt:g} Hz); give a TIME of at most "
                f"{last_s:.2f} s (its last step)")
        raise ContactMimicError(
            f"toggle {t:g}:{mode} comes after the run's last step: --max-steps {steps} stops "
            f"at {steps * control_dt:.2f} s of the {clip_s:.2f} s clip; give a TIME of at most "
            f"{last_s:.2f} s or a larger --max-steps")


@dataclass(frozen=True)
class PolicyFiles:
    onnx: Path
    scene: Path
    clip: Path


def resolve_onnx(policy_dir: Path | None, onnx: Path | None) -> Path:
    """``--policy DIR``'s policy.onnx, or ``--onnx FILE``."""
    if policy_dir is not None:
        onnx = policy_dir / "policy.onnx"
        if not onnx.is_file():
            raise ContactMimicError(f"{policy_dir} has no policy.onnx; ship the run with "
                                    "tools/ship_policy.py (it exports one)")
    if onnx is None or not onnx.is_file():
        raise ContactMimicError(f"ONNX file {onnx} not found; pass --policy policies/<Task> "
                                "or --onnx FILE")
    return onnx


def resolve_files(onnx: Path, clip: Path | None, scene: Path | None,
                  contract_clip: str) -> PolicyFiles:
    """The files beside ``onnx``: scene.xml (unless ``scene``) and the clip the metadata
    names (``contract_clip``; unless ``clip``)."""
    scene = scene or onnx.parent / "scene.xml"
    if not scene.is_file():
        raise ContactMimicError(f"scene {scene} not found; re-export the policy (the export "
                                "writes scene.xml beside policy.onnx) or pass --scene")
    if clip is None:
        named = Path(contract_clip)
        tries = [named, onnx.parent / named, resolve_clip_path(named)]
        clip = next((p for p in tries if p.is_file()), None)
        if clip is None:
            raise ContactMimicError(f"the policy's clip {named} was not found (here, beside the "
                                    "policy or in the repository); pass --clip")
    elif not clip.is_file():
        raise ContactMimicError(f"clip {clip} not found; pass the clip the policy was trained on")
    return PolicyFiles(onnx=onnx, scene=scene, clip=clip)


def check_clip_toggles(toggles: tuple[tuple[float, str], ...], clip: Path,
                       max_steps: int | None) -> None:
    """``check_toggles`` against ``clip`` (its frame rate is the policy's: the check refuses
    another) and the ``--max-steps`` cap."""
    if not toggles:
        return
    data = load_clip(clip)
    whole = data.num_frames - 1
    steps = whole if max_steps is None else min(max_steps, whole)
    check_toggles(toggles, steps, 1.0 / data.fps, whole)
