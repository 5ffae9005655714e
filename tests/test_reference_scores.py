"""Every shipped motion's reference on its own contact rewards (``eval/reference_score.py``):
a robot held exactly on the near reference (labels as the clip has them) gets no keep-away
penalty (r_cd- = 0), and where the held pose makes its labelled contact, a label match
>= 0.9 that flipping the task labels off lowers. The clips whose held pose does not make
its task contact are listed with the reason (strict xfail: fixing one fails the test until
it is taken off the list)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
import torch

from contactmimic.eval.reference_score import (
    ReferenceScore,
    hold_on_reference,
    reference_env,
    score_reference,
)
from contactmimic.mdp import contact_math
from contactmimic.tasks.contact.settings import registered_motions

MOTIONS = tuple(m.name for m in registered_motions())
FRAMES = 16  # as the table of docs/contact_terms.md (tools/reference_scores.py)
HELD_POSE_MISSES_ITS_CONTACT: dict[str, str] = {
    # Motions whose held reference does not make its task contact (none today), with the
    # reason; a strict xfail, so a fixed clip fails the test until it leaves this list.
}


@cache
def _score(task: str) -> ReferenceScore:
    return score_reference(reference_env(task, FRAMES), task)


@pytest.mark.parametrize("task", MOTIONS)
def test_no_keep_away_penalty_on_the_reference(task: str) -> None:
    assert _score(task).distance_penalty == 0.0, _score(task).row()


@pytest.mark.parametrize("task", [
    pytest.param(t, marks=pytest.mark.xfail(reason=HELD_POSE_MISSES_ITS_CONTACT[t], strict=True))
    if t in HELD_POSE_MISSES_ITS_CONTACT else t for t in MOTIONS])
def test_the_held_reference_makes_its_contact_and_the_flip_is_penalised(task: str) -> None:
    score = _score(task)
    assert score.label_match >= 0.9, score.row()
    assert score.flipped_frames > 0, score.row()  # the clip has task contact to flip
    assert score.flipped_label_match < score.on_label_match, score.row()
    assert score.passes


def test_held_pose_makes_its_labelled_contact_and_the_geometry_gap_would_penalise_it() -> None:
    """By hand on Sit-Front-Table: on a seated frame the held pelvis presses on the seat
    (> 1 N, labelled), and the reference's thighs, unlabelled on the seat's edge or the
    table, are within delta of a part by the collision-geometry gap but not by the origin
    distance: the geometry option would penalise the reference itself."""
    env = reference_env("Sit-Front-Table", 4)
    cmd = env.command_manager.get_term("motion")
    pelvis, seat = cmd.body_names.index("pelvis"), cmd.part_names.index("chair/seat")
    seated = np.flatnonzero(cmd.clip.contact_labels[:, pelvis, seat])
    frames = np.full(env.num_envs, seated[len(seated) // 2])
    hold_on_reference(env, frames, np.zeros(env.num_envs, dtype=bool))
    contacts = env.scene.contacts  # the chair's and the table's parts side by side
    assert (contacts.force()[:, pelvis, seat] > 1.0).all()
    target = cmd.target_labels
    origin = contact_math.distance_penalty(target, contacts.distance("origin"))
    geometry = contact_math.distance_penalty(target, contacts.distance("geometry"))
    assert torch.equal(origin, torch.zeros_like(origin))
    assert (geometry < 0.0).all()
