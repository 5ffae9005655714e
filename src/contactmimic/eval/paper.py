"""The paper's published evaluation figures (appendix: per-motion controllability, the
BeyondMimic comparison, the augmentation ablation), keyed by our motion names, so that a
results page can print them beside ours.

The paper's four trajectory sets map onto ours as T_near^on = ``near_on``,
T_far^off = ``far_off``, T_near^off = ``near_off`` and T_far^on = ``far_on``. Every
figure is (mean, std) over the paper's evaluation episodes; impulses are per control step
(N s), MPJPE in cm, object displacement in m. For the free-object motions the paper's
torque column holds the object displacement instead (``key`` is then ``"displacement"``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

Stat = tuple[float, float]
"""(mean, std) as the paper prints it."""


@dataclass(frozen=True)
class PaperContact:
    """Contact bodies and impulse per step of one trajectory set."""

    contact_bodies: Stat
    impulse: Stat


@dataclass(frozen=True)
class PaperSet(PaperContact):
    """One row of the controllability table."""

    ref: float
    key: Stat  # key-joint torque (N m), or object displacement (m) for free objects


@dataclass(frozen=True)
class PaperMotion:
    sets: dict[str, PaperSet]
    key: str  # the paper's key joint ("hip", "waist pitch", ...) or "displacement"
    beyondmimic: dict[str, Stat | None]  # near + on: contact_bodies, impulse, disp, mpjpe
    ours_mpjpe: Stat
    no_aug: dict[str, PaperContact]  # near_on and near_off of the No-Aug ablation


def paper_key_joint(task: str, key_joints: Mapping[str, str]) -> str | None:
    """The robot's joint whose torque the paper reports for the task's motion (its key
    joint, by the role the paper's table names, looked up in the robot's
    ``RobotCfg.key_joints``), None for a free-object motion (the paper reports the
    displacement there) or a motion not in the paper."""
    p = paper_motion(task)
    return None if p is None else key_joints.get(p.key)


def _sets(*rows: tuple[Stat, float, Stat, Stat]) -> dict[str, PaperSet]:
    """Rows as the paper prints them: (contact bodies, Ref, impulse, key), T_A..T_D."""
    names = ("near_on", "far_off", "near_off", "far_on")
    return {n: PaperSet(contact_bodies=bodies, impulse=impulse, ref=ref, key=key)
            for n, (bodies, ref, impulse, key) in zip(names, rows, strict=True)}


def _no_aug(bodies_on: Stat, bodies_off: Stat, imp_on: Stat, imp_off: Stat
            ) -> dict[str, PaperContact]:
    return {"near_on": PaperContact(bodies_on, imp_on),
            "near_off": PaperContact(bodies_off, imp_off)}


def _bm(bodies: Stat, impulse: Stat, mpjpe: Stat, disp: Stat | None = None
        ) -> dict[str, Stat | None]:
    return {"contact_bodies": bodies, "impulse": impulse, "object_displacement": disp,
            "mpjpe": mpjpe}


PAPER: dict[str, PaperMotion] = {
    "Wipe-Whiteboard": PaperMotion(
        _sets(((0.65, 0.45), 0.34, (0.44, 0.37), (-2.07, 1.61)),
              ((0.25, 0.25), 0.00, (0.04, 0.06), (-0.44, 0.30)),
              ((0.52, 0.44), 0.34, (0.12, 0.13), (-0.76, 0.60)),
              ((0.33, 0.39), 0.00, (0.07, 0.11), (-0.53, 0.46))),
        "R wrist pitch", _bm((0.01, 0.09), (0.00, 0.03), (3.9, 1.0)), (3.6, 0.8),
        _no_aug((0.34, 0.40), (0.17, 0.24), (0.08, 0.12), (0.04, 0.08))),
    "Sit-Front-Table": PaperMotion(
        _sets(((1.76, 0.33), 2.68, (0.59, 0.22), (-1.46, 6.26)),
              ((0.08, 0.19), 0.00, (0.01, 0.09), (-12.12, 5.08)),
              ((0.51, 0.64), 2.68, (0.11, 0.21), (-14.91, 7.54)),
              ((0.57, 0.46), 0.00, (0.58, 2.70), (-4.65, 8.78))),
        "waist pitch", _bm((1.51, 0.51), (4.14, 8.20), (5.8, 1.9)), (5.2, 2.5),
        _no_aug((1.20, 0.44), (0.94, 0.49), (1.63, 1.50), (0.44, 0.42))),
    "Lean-Backrest-I": PaperMotion(
        _sets(((1.38, 1.27), 2.57, (1.41, 1.46), (19.2, 8.4)),
              ((0.51, 0.49), 1.36, (0.16, 0.27), (29.4, 17.3)),
              ((0.68, 0.65), 2.57, (0.48, 0.64), (24.1, 12.5)),
              ((0.60, 0.48), 1.36, (0.28, 0.26), (26.7, 13.3))),
        "hip", _bm((0.12, 0.24), (0.04, 0.15), (7.1, 2.2)), (4.8, 1.3),
        _no_aug((0.34, 0.51), (0.37, 0.40), (0.29, 0.66), (0.57, 1.19))),
    "Lean-Backrest-II": PaperMotion(
        _sets(((0.60, 0.39), 0.70, (0.63, 0.55), (26.7, 12.0)),
              ((0.00, 0.02), 0.00, (0.00, 0.06), (40.7, 18.9)),
              ((0.14, 0.24), 0.70, (0.17, 0.37), (32.2, 16.6)),
              ((0.02, 0.11), 0.00, (0.03, 0.27), (40.8, 21.1))),
        "hip", _bm((0.39, 0.35), (0.59, 0.58), (4.9, 1.9)), (5.9, 3.0),
        _no_aug((0.38, 0.39), (0.42, 0.45), (0.51, 0.69), (1.04, 1.42))),
    "Step-Foot-Chair": PaperMotion(
        _sets(((0.61, 0.48), 0.64, (1.62, 1.33), (0.10, 11.62)),
              ((0.62, 0.48), 0.00, (1.60, 1.31), (-26.66, 19.59)),
              ((0.60, 0.48), 0.64, (1.16, 1.01), (-4.13, 14.82)),
              ((0.61, 0.48), 0.00, (1.59, 1.32), (-2.77, 11.17))),
        "L hip pitch", _bm((0.62, 0.48), (1.29, 1.06), (3.9, 1.5)), (4.3, 1.3),
        _no_aug((0.60, 0.45), (0.62, 0.48), (1.47, 1.19), (1.23, 1.02))),
    "Sit-On-Table": PaperMotion(
        _sets(((0.66, 0.47), 0.53, (0.51, 0.60), (2.43, 5.29)),
              ((0.04, 0.18), 0.00, (0.03, 0.25), (-5.99, 4.97)),
              ((0.03, 0.16), 0.53, (0.02, 0.20), (-5.91, 5.01)),
              ((0.67, 0.46), 0.00, (0.48, 0.43), (1.61, 5.29))),
        "waist roll", _bm((0.22, 0.34), (0.44, 0.85), (9.5, 5.0)), (9.6, 3.2),
        _no_aug((0.06, 0.17), (0.04, 0.14), (0.06, 0.48), (0.02, 0.16))),
    "Lean-Against-Table": PaperMotion(
        _sets(((0.12, 0.30), 0.21, (0.10, 0.51), (8.4, 6.4)),
              ((0.05, 0.21), 0.02, (0.03, 0.16), (7.8, 8.7)),
              ((0.05, 0.22), 0.21, (0.03, 0.16), (7.9, 8.9)),
              ((0.13, 0.43), 0.02, (0.09, 0.32), (8.0, 9.0))),
        "waist pitch", _bm((0.07, 0.25), (0.03, 0.15), (5.3, 4.3)), (5.9, 4.0),
        _no_aug((0.15, 0.43), (0.15, 0.43), (0.08, 0.23), (0.09, 0.25))),
    "Sit-And-Squat": PaperMotion(
        _sets(((0.53, 0.51), 1.28, (2.18, 2.22), (19.0, 7.5)),
              ((0.01, 0.05), 1.28, (0.02, 0.24), (15.1, 6.9)),
              ((0.08, 0.22), 1.28, (0.05, 0.18), (11.4, 4.7)),
              ((0.81, 0.80), 1.28, (1.88, 2.19), (13.8, 5.3))),
        "hip", _bm((0.12, 0.24), (0.04, 0.15), (7.1, 2.2)), (5.6, 1.6),
        _no_aug((0.47, 0.50), (0.46, 0.46), (1.57, 1.66), (1.17, 1.72))),
    "Kick-Chair": PaperMotion(
        _sets(((0.01, 0.08), 0.09, (0.01, 0.12), (0.31, 0.15)),
              ((0.01, 0.08), 0.04, (0.01, 0.18), (0.16, 0.13)),
              ((0.00, 0.05), 0.09, (0.00, 0.06), (0.26, 0.10)),
              ((0.01, 0.06), 0.04, (0.01, 0.09), (0.17, 0.10))),
        "displacement", _bm((0.02, 0.09), (0.02, 0.23), (4.0, 1.4), (0.15, 0.13)), (3.8, 1.2),
        _no_aug((0.01, 0.06), (0.01, 0.07), (0.01, 0.27), (0.01, 0.12))),
    "Pick-Up-Box": PaperMotion(
        _sets(((1.85, 0.94), 1.89, (1.73, 1.18), (0.49, 0.47)),
              ((0.36, 0.68), 0.00, (0.21, 0.72), (0.18, 0.26)),
              ((0.29, 0.63), 1.89, (0.17, 0.59), (0.20, 0.24)),
              ((1.22, 1.20), 0.00, (1.17, 1.40), (0.50, 0.46))),
        "displacement", _bm((0.29, 0.59), (0.09, 0.22), (3.7, 5.2), (0.03, 0.01)), (7.5, 3.5),
        _no_aug((2.08, 0.92), (1.95, 0.93), (1.58, 1.13), (1.85, 1.26))),
}
"""Per motion, the paper's tables (motions it does not evaluate are absent)."""


def paper_motion(task: str) -> PaperMotion | None:
    """The paper's figures for a task or one of its baselines (``-No-Aug``,
    ``-Keypoint-Only`` and far variants share their motion's entry), or None."""
    return PAPER.get(base_motion(task))


BASELINE_SUFFIXES = ("-Keypoint-Only", "-No-Aug")


def base_motion(task: str) -> str:
    """``Sit-And-Squat-No-Aug`` -> ``Sit-And-Squat``; a motion name is returned as is."""
    for suffix in BASELINE_SUFFIXES:
        if task.endswith(suffix):
            return task[: -len(suffix)]
    return task
