"""Evaluation metrics against hand computation on hand-built rollouts."""

from __future__ import annotations

import numpy as np
import pytest

from contactmimic.eval.metrics import (
    Rollout,
    contact_bodies,
    contact_impulse,
    episode_impulse,
    key_joint_torque,
    mpjpe_cm,
    object_displacement,
    summarize,
)


def rollout() -> Rollout:
    T, E, B, P, K = 4, 2, 3, 2, 2
    force = np.zeros((T, E, B, P))
    force[:, 0, 0, 1] = 10.0  # episode 0: body 0 pushes part 1 with 10 N every step
    force[1:3, 0, 2, 1] = 5.0  # body 2 joins at steps 1 and 2
    force[:, 1, 1, 0] = 50.0  # episode 1 touches only the other part
    force[:, 1, 1, 1] = 0.5  # and part 1 below the 1 N threshold
    alive = np.ones((T, E), dtype=bool)
    alive[3, 1] = False  # episode 1 failed after 3 steps
    body = np.zeros((T, E, K, 3))
    body[..., 1, 0] = 1.0  # body 1 is 1 m in front of the pelvis (body 0)
    ref = body.copy()
    ref[..., 1, 0] = 1.03  # the reference says 1.03 m: 3 cm error on one of two bodies
    ref[..., :, 2] += 5.0  # a common offset of the whole reference does not count
    obj = np.zeros((T, E, 3))
    obj[:, 0, 0] = [0.0, 0.1, 0.2, 0.3]
    obj[:, 1, 1] = [0.0, 0.4, 0.5, 9.0]  # the step after the failure does not count
    torque = np.array([[1.0, 2.0], [3.0, 2.0], [5.0, 2.0], [7.0, 100.0]])
    return Rollout(dt=0.02, alive=alive, failed=np.array([False, True]), force=force,
                   target_parts=(1,), body_pos=body, ref_body_pos=ref, pelvis_index=0,
                   key_torque=torque, object_pos=obj)


def test_contact_bodies_and_impulse_by_hand() -> None:
    r = rollout()
    assert contact_bodies(r) == pytest.approx([(1 + 2 + 2 + 1) / 4, 0.0])
    # episode 0: (10 * 4 + 5 * 2) N * 0.02 s = 1.0 N s; episode 1: 0.5 N counts as force
    assert episode_impulse(r) == pytest.approx([1.0, 0.5 * 3 * 0.02])
    # the paper's figure is per control step: over 4 and 3 counted steps
    assert contact_impulse(r) == pytest.approx([1.0 / 4, 0.5 * 0.02])


def test_mpjpe_torque_displacement_failure_by_hand() -> None:
    r = rollout()
    assert mpjpe_cm(r) == pytest.approx([1.5, 1.5])  # (0 + 3 cm) / 2 bodies
    assert key_joint_torque(r) == pytest.approx([4.0, 2.0])
    assert object_displacement(r) == pytest.approx([0.3, 0.5])
    s = summarize(r)
    assert s["failure_rate"]["mean"] == 0.5
    assert s["contact_bodies"]["mean"] == pytest.approx(0.75)
    assert s["contact_bodies"]["std"] == pytest.approx(0.75)


def test_displacement_of_several_free_objects_is_the_largest() -> None:
    """(T, E, K, 3) positions of K = 2 free objects: per episode the largest displacement
    (episode 0: the first moves 0.3 m, the second 0.6 m; episode 1: 0.5 m and 0 before its
    failure)."""
    import dataclasses

    r = rollout()
    second = np.zeros_like(r.object_pos)
    second[:, 0, 2] = [0.0, 0.2, 0.4, 0.6]
    both = np.stack([r.object_pos, second], axis=2)
    assert object_displacement(dataclasses.replace(r, object_pos=both)) == pytest.approx(
        [0.6, 0.5])
