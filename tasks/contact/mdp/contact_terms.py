"""Contact-aware observation and reward terms (paper section 3.1). They read the command's
commanded labels c̄[b, p] and the robot's contacts with the scene's objects
(``env.scene.contacts``: |F|(b, p), d(b, p) over the parts of every object)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, cast

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.mdp import contact_math
from contactmimic.mdp.deploy_terms import deploy_observation
from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommand
from contactmimic.tasks.contact.mdp.contact_command_base import in_contact
from contactmimic.utils.math import matrix_first_two_columns, subtract_frame

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.sim.entities import SceneContacts
    from contactmimic.sim.object_view import DistanceKind


def _cmd(env: ManagerBasedRLEnv, command_name: str) -> ContactMotionCommand:
    return cast(ContactMotionCommand, env.command_manager.get_term(command_name))


def _object(env: ManagerBasedRLEnv) -> SceneContacts:
    if env.scene.contacts is None:
        raise ContactMimicError(
            "contact terms need a task with an object; add one to SceneCfg.objects "
            "(make_contact_env_cfg)")
    return env.scene.contacts


def actual_contact(env: ManagerBasedRLEnv, threshold: float = 1.0) -> torch.Tensor:
    """(N, B, P) c[b, p] = |F| > threshold newtons."""
    return in_contact(env, _object(env), threshold)


def body_part_distance(env: ManagerBasedRLEnv, kind: DistanceKind = "origin") -> torch.Tensor:
    """(N, B, P) d(b, p) (m): ``origin`` from the origin of body b to the surface of part p
    (the paper's), ``geometry`` the gap between b's collision geoms and part p."""
    return _object(env).distance(kind)


# observations ------------------------------------------------------------------
@deploy_observation("contact_command")
def contact_command(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """(N, B) the reference contact label c̄[t, b] the policy is conditioned on."""
    return _cmd(env, command_name).contact_command


def actual_contact_state(env: ManagerBasedRLEnv, threshold: float = 1.0) -> torch.Tensor:
    """(N, B * P) the simulated contact state (privileged, critic)."""
    return actual_contact(env, threshold).flatten(1).float()


def episode_kind(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """(N, 4) the kind of episode, as 0/1: object present, task label flipped, far
    (inflated-geometry) keypoints, standing still (privileged, critic only: the value of a
    state differs between "object removed" and "object there, label flipped", which the
    actor's observations do not tell apart)."""
    cmd = _cmd(env, command_name)
    return torch.stack((~cmd.removed, cmd.flip, cmd.clip_index > 0, cmd.stand), dim=1).float()


def object_pose_b(env: ManagerBasedRLEnv, command_name: str) -> torch.Tensor:
    """(N, 9) the object's position and orientation (2 matrix columns) in the robot anchor
    frame (privileged: a free object's state)."""
    cmd = _cmd(env, command_name)
    pos, quat = cmd.object_pose_w
    p, q = subtract_frame(cmd.robot_anchor_pos_w, cmd.robot_anchor_quat_w, pos, quat)
    return torch.cat((p, matrix_first_two_columns(q)), dim=-1)


# rewards -----------------------------------------------------------------------
LabelMatchOver = Literal["body", "pair"]


def contact_label_match(
    env: ManagerBasedRLEnv,
    command_name: str,
    mode: str = "balanced",
    fp_weight: float = 1.0,
    threshold: float = 1.0,
    over: LabelMatchOver = "body",
) -> torch.Tensor:
    """r_lm: ``balanced`` (TPR + TNR) / 2 or ``tp_fp`` TPR - fp_weight * FPR; empty sets
    count as rate 1. ``over="body"`` (the authors' release): the rates over the contact
    bodies, a labelled body right where it touches its labelled part, an unlabelled one where
    it touches nothing (``contact_math.body_labels``); ``"pair"``: over every (body, part)
    pair, where one body on the seat against its label costs 1 / (bodies x parts)."""
    target = _cmd(env, command_name).target_labels
    actual = actual_contact(env, threshold)
    if over == "body":
        return contact_math.body_label_match(target, actual, mode=mode, fp_weight=fp_weight)
    if over == "pair":
        return contact_math.label_match(target, actual, mode=mode, fp_weight=fp_weight)
    raise ContactMimicError(f"contact_label_match over={over!r}: use 'body' or 'pair'")


def contact_distance(
    env: ManagerBasedRLEnv,
    command_name: str,
    sigma: float = 0.2,
    delta: float = 0.05,
    distance: DistanceKind = "origin",
) -> torch.Tensor:
    """r_cd = mean over S+ of exp(-d^2 / 2 sigma^2) - fraction of S- closer than delta.

    ``distance``: ``origin`` (default, the paper's d(b, p): body origin to part surface) or
    ``geometry`` (the collision-geometry gap, which is ~0 wherever a body rests near a part,
    so the keep-away half also fires where the reference itself passes close by)."""
    target = _cmd(env, command_name).target_labels
    return contact_math.contact_distance(
        target, body_part_distance(env, distance), sigma=sigma, delta=delta
    )


def undesired_contacts_unless_commanded(
    env: ManagerBasedRLEnv,
    command_name: str,
    sensor: str,
    threshold: float = 1.0,
) -> torch.Tensor:
    """Contacts of the pairs of contact sensor ``sensor`` (``SceneCfg.sensors``, e.g. the
    floor contacts of bodies that should not touch the ground), except those of bodies
    whose contact label is on (a commanded contact is never undesired)."""
    cmd = _cmd(env, command_name)
    contacts = env.scene.sensors[sensor]
    body_col = env.constant(
        ("label_column", command_name, sensor),
        lambda: torch.tensor(
            [cmd.body_names.index(b) if b in cmd.body_names else -1 for b in contacts.bodies],
            device=env.device,
        ),
    )
    touching = contacts.force_magnitude() > threshold
    labels = torch.cat((cmd.contact_command, torch.zeros_like(cmd.contact_command[:, :1])), 1)
    commanded = labels[:, body_col] > 0.5  # -1 picks the zero column
    return (touching & ~commanded).float().sum(-1)
