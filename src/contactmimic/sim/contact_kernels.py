"""Warp kernels over the live entries of mujoco-warp's contact buffer: the contact
reduction's (``sim/contact_reduction.py``) and the start clearance's
(``sim/start_clearance.py``).

Each contact kernel runs one thread per entry of the buffer and returns at once past
``nacon[0]``: its work scales with the contacts detected, not with the buffer's capacity
(most of which is empty at the sizes a card runs). The reduction adds a contact's force into
its (world, slot) row with ``wp.atomic_add``; a robot-object contact of the clearance folds
into its world's slot with ``wp.atomic_max`` / ``wp.atomic_min``, whose results do not depend
on the order the contacts arrive in. Geom ids are clamped as the torch forms before them
clamped them, so an entry counts where it counted before.
"""

from __future__ import annotations

import warp as wp

ROBOT = 1
"""``side`` of a robot geom."""
OBJECT = 2
"""``side`` of an object geom (0: neither)."""


@wp.func
def _object_to_robot(
    g0: int, g1: int, side: wp.array(dtype=wp.int32), frame: wp.mat33
) -> wp.vec4:
    """(normal from the object to the robot, 1) for a robot-object contact of geoms g0, g1
    (a flex's -1 reads as geom 0), else zeros."""
    s0 = side[wp.max(g0, 0)]
    s1 = side[wp.max(g1, 0)]
    n = wp.vec3(frame[0, 0], frame[0, 1], frame[0, 2])  # from geom 0 to geom 1
    if s0 == OBJECT and s1 == ROBOT:
        return wp.vec4(n[0], n[1], n[2], 1.0)
    if s0 == ROBOT and s1 == OBJECT:
        return wp.vec4(-n[0], -n[1], -n[2], 1.0)
    return wp.vec4(0.0)


@wp.kernel
def separating_bounds(
    nacon: wp.array(dtype=wp.int32),
    geom: wp.array(dtype=wp.vec2i),
    worldid: wp.array(dtype=wp.int32),
    dist: wp.array(dtype=wp.float32),
    frame: wp.array(dtype=wp.mat33),
    side: wp.array(dtype=wp.int32),
    num_worlds: int,
    margin: float,
    up: wp.array2d(dtype=wp.float32),
    down: wp.array2d(dtype=wp.float32),
):
    """Per world and axis the largest (``up``) and smallest (``down``, both from 0) component
    of (depth + margin) x normal over its penetrating robot-object contacts."""
    c = wp.tid()
    if c >= nacon[0]:
        return
    pair = _object_to_robot(geom[c][0], geom[c][1], side, frame[c])
    depth = -dist[c]
    if pair[3] == 0.0 or not depth > 0.0:
        return
    w = wp.clamp(worldid[c], 0, num_worlds - 1)
    scale = depth + margin
    for k in range(3):
        want = scale * pair[k]
        wp.atomic_max(up, w, k, wp.max(want, 0.0))
        wp.atomic_min(down, w, k, wp.min(want, 0.0))


@wp.kernel
def move_robots(
    up: wp.array2d(dtype=wp.float32),
    down: wp.array2d(dtype=wp.float32),
    mask: wp.array(dtype=wp.bool),
    robot_weight: wp.array(dtype=wp.float32),
    root_qpos_adr: int,
    qpos: wp.array2d(dtype=wp.float32),
    geom_xpos: wp.array2d(dtype=wp.vec3),
    total: wp.array2d(dtype=wp.float32),
):
    """One thread per (world, geom): the world's shift (up + down, never down, zero outside
    the mask) moves its robot's geoms (weight 1; the others add shift x 0, as the torch
    form did); the world's geom-0 thread also moves the root and adds to ``total``."""
    w, g = wp.tid()
    shift = wp.vec3(up[w, 0] + down[w, 0], up[w, 1] + down[w, 1],
                    wp.max(up[w, 2] + down[w, 2], 0.0))
    if not mask[w]:
        shift = wp.vec3(0.0)
    geom_xpos[w, g] = geom_xpos[w, g] + shift * robot_weight[g]
    if g == 0:
        for k in range(3):
            qpos[w, root_qpos_adr + k] = qpos[w, root_qpos_adr + k] + shift[k]
            total[w, k] = total[w, k] + shift[k]


@wp.kernel
def flag_penetrating(
    nacon: wp.array(dtype=wp.int32),
    geom: wp.array(dtype=wp.vec2i),
    worldid: wp.array(dtype=wp.int32),
    dist: wp.array(dtype=wp.float32),
    frame: wp.array(dtype=wp.mat33),
    side: wp.array(dtype=wp.int32),
    num_worlds: int,
    penetrating: wp.array(dtype=wp.int32),
):
    """1 into the world of every robot-object contact with a negative distance."""
    c = wp.tid()
    if c >= nacon[0]:
        return
    pair = _object_to_robot(geom[c][0], geom[c][1], side, frame[c])
    if pair[3] == 0.0 or not -dist[c] > 0.0:
        return
    wp.atomic_max(penetrating, wp.clamp(worldid[c], 0, num_worlds - 1), 1)


@wp.kernel
def copy_live_contacts(
    nacon: wp.array(dtype=wp.int32),
    geom: wp.array(dtype=wp.vec2i),
    worldid: wp.array(dtype=wp.int32),
    dist: wp.array(dtype=wp.float32),
    frame: wp.array(dtype=wp.mat33),
    nacon_out: wp.array(dtype=wp.int32),
    geom_out: wp.array(dtype=wp.vec2i),
    worldid_out: wp.array(dtype=wp.int32),
    dist_out: wp.array(dtype=wp.float32),
    frame_out: wp.array(dtype=wp.mat33),
):
    """The live entries (below ``nacon[0]``) and the count of one contact buffer into
    another; entries past the count are stale in both and are left alone."""
    c = wp.tid()
    n = nacon[0]
    if c == 0:
        nacon_out[0] = n
    if c >= n:
        return
    geom_out[c] = geom[c]
    worldid_out[c] = worldid[c]
    dist_out[c] = dist[c]
    frame_out[c] = frame[c]


@wp.kernel
def reduce_slots(
    nacon: wp.array(dtype=wp.int32),
    geom: wp.array2d(dtype=wp.int32),
    worldid: wp.array(dtype=wp.int32),
    force: wp.array2d(dtype=wp.float32),
    slot_of_pair: wp.array(dtype=wp.int32),
    sign_of_pair: wp.array(dtype=wp.float32),
    ngeom: int,
    num_worlds: int,
    num_slots: int,
    sums: wp.array2d(dtype=wp.float32),
):
    """A live contact of a slot adds its signed world-frame force to its (world, slot)
    row."""
    c = wp.tid()
    if c >= nacon[0]:
        return
    g0 = wp.clamp(geom[c, 0], 0, ngeom - 1)
    g1 = wp.clamp(geom[c, 1], 0, ngeom - 1)
    pair = g0 * ngeom + g1
    slot = slot_of_pair[pair]
    if slot < 0:
        return
    sign = sign_of_pair[pair]
    row = wp.clamp(worldid[c], 0, num_worlds - 1) * num_slots + slot
    for k in range(3):
        wp.atomic_add(sums, row, k, force[c, k] * sign)
