"""d(b, p): the gap between a robot body's collision geometry and an object part, on device.

For every world, contact body b and object part p, one warp thread finds the distance
between the solids of b's collision geoms and p's primitives (sphere, capsule, cylinder,
box) by alternating projections: start at the centre of a robot geom, project onto the part
primitive, project that point back onto the robot geom, and repeat. For two convex solids
the pair of points converges to a nearest pair, so the distance converges to the gap from
above (every iterate is a real pair of points, one in each solid); overlapping solids give
0. Where faces or edges are nearly parallel the projections converge slowly; for boxes,
capsules and spheres a nearest pair then lies on a segment of one solid (a box edge, the
capsule axis, the sphere centre), and the gap along a segment to the other (convex) solid
is a convex function of the position on it, so a golden-section search over every segment
of each solid gives the exact gap (cylinders add rim points instead). d(b, p) is the
minimum over (geom of b, primitive of p). The pose of each geom comes from its body's
``xpos``/``xmat``, so the kernel runs after every kinematics pass (the physics step's last
one and the one after reset writes).

This is the ``geometry`` kind of d(b, p) (``ObjectView.distance("geometry")``): the
distance the reference labels use (MuJoCo's ``mj_geomDistance`` below 1 cm,
``retarget/labels.py``). The contact reward's default is the paper's ``origin`` kind, the
distance of body b's origin from the part's surface (``sim/object_view.py``), which stays
8-19 cm when a body rests on a part (pelvis on a seat, wrists on a table); this gap is ~0
there, so a keep-away penalty on it also fires where the reference itself passes close by.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import torch
import warp as wp

from contactmimic.errors import ContactMimicError
from contactmimic.objects.mjcf import part_geom_ids
from contactmimic.objects.parts import ObjectCfg
from contactmimic.sim.contact_reduction import geom_ids

if TYPE_CHECKING:
    from contactmimic.sim.simulator import Simulator

_SPHERE, _CAPSULE, _CYLINDER, _BOX = (
    int(mujoco.mjtGeom.mjGEOM_SPHERE),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER),
    int(mujoco.mjtGeom.mjGEOM_BOX),
)
_PART_TYPES = {"sphere": _SPHERE, "capsule": _CAPSULE, "cylinder": _CYLINDER, "box": _BOX}

DEFAULT_ITERATIONS = 12
"""Alternating projections per (geom, primitive) pair."""
EXACT_WITHIN = 0.15
"""Pairs whose bounding spheres are closer than this (m) also get the exact segment
searches: with them the gap matches ``mj_geomDistance`` to a millimetre
(tests/test_body_part_distance.py); farther pairs keep the projections' upper bound, a few
millimetres high at most where the shapes are nearly parallel."""


@wp.func
def _project_local(x: wp.vec3, gtype: int, size: wp.vec3) -> wp.vec3:
    """Nearest point of the solid primitive (in its own frame) to ``x``."""
    if gtype == 6:  # box: half sizes
        return wp.vec3(
            wp.clamp(x[0], -size[0], size[0]),
            wp.clamp(x[1], -size[1], size[1]),
            wp.clamp(x[2], -size[2], size[2]),
        )
    if gtype == 2:  # sphere: radius
        n = wp.length(x)
        if n > size[0]:
            return x * (size[0] / n)
        return x
    if gtype == 3:  # capsule: radius, half length along z
        c = wp.vec3(0.0, 0.0, wp.clamp(x[2], -size[1], size[1]))
        v = x - c
        n = wp.length(v)
        if n > size[0]:
            return c + v * (size[0] / n)
        return x
    # cylinder: radius, half length along z
    z = wp.clamp(x[2], -size[1], size[1])
    r = wp.sqrt(x[0] * x[0] + x[1] * x[1])
    s = wp.float32(1.0)  # dynamic: assigned below
    if r > size[0]:
        s = size[0] / r
    return wp.vec3(x[0] * s, x[1] * s, z)


@wp.func
def _project(x: wp.vec3, pos: wp.vec3, rot: wp.mat33, gtype: int, size: wp.vec3) -> wp.vec3:
    local = wp.transpose(rot) * (x - pos)
    return pos + rot * _project_local(local, gtype, size)


GOLDEN_STEPS = wp.constant(16)
"""Golden-section steps per segment: the bracket shrinks to 0.618^16 = 5e-4 of its length."""


@wp.func
def _num_segments(gtype: int) -> int:
    if gtype == 6:
        return 12
    if gtype == 3 or gtype == 2:
        return 1
    return 16


@wp.func
def _segment_end(gtype: int, size: wp.vec3, i: int, end: int) -> wp.vec3:
    """End ``end`` (0 or 1) of segment ``i`` of a primitive, in its own frame: the 12 box
    edges, the capsule axis, the sphere centre (a point), or 16 cylinder rim points."""
    e = float(2 * end - 1)
    if gtype == 6:
        k = i // 4
        s1 = float(2 * (i % 2) - 1)
        s2 = float(2 * ((i // 2) % 2) - 1)
        if k == 0:
            return wp.vec3(e * size[0], s1 * size[1], s2 * size[2])
        if k == 1:
            return wp.vec3(s1 * size[0], e * size[1], s2 * size[2])
        return wp.vec3(s1 * size[0], s2 * size[1], e * size[2])
    if gtype == 3:
        return wp.vec3(0.0, 0.0, e * size[1])
    if gtype == 2:
        return wp.vec3(0.0, 0.0, 0.0)
    a = float(i % 8) * 0.7853981633974483
    return wp.vec3(size[0] * wp.cos(a), size[0] * wp.sin(a), float(2 * (i // 8) - 1) * size[1])


@wp.func
def _segment_radius(gtype: int, size: wp.vec3) -> float:
    if gtype == 3 or gtype == 2:
        return size[0]
    return 0.0


@wp.func
def _point_gap(x: wp.vec3, r: float, pos: wp.vec3, rot: wp.mat33, gtype: int,
               size: wp.vec3) -> float:
    return wp.max(wp.length(x - _project(x, pos, rot, gtype, size)) - r, 0.0)


@wp.func
def _segment_gap(
    pos_a: wp.vec3, rot_a: wp.mat33, type_a: int, size_a: wp.vec3,
    pos_b: wp.vec3, rot_b: wp.mat33, type_b: int, size_b: wp.vec3,
) -> float:
    """Smallest gap between the segments of solid A (box edges, capsule axis swept by its
    radius, sphere centre) and solid B. Along a segment the gap to a convex solid is a
    convex function, so a golden-section search (plus both ends) finds its minimum."""
    r = _segment_radius(type_a, size_a)
    best = wp.float32(1.0e6)
    for i in range(_num_segments(type_a)):
        a = pos_a + rot_a * _segment_end(type_a, size_a, i, 0)
        b = pos_a + rot_a * _segment_end(type_a, size_a, i, 1)
        best = wp.min(best, _point_gap(a, r, pos_b, rot_b, type_b, size_b))
        best = wp.min(best, _point_gap(b, r, pos_b, rot_b, type_b, size_b))
        lo = wp.float32(0.0)
        hi = wp.float32(1.0)
        for _ in range(GOLDEN_STEPS):
            t1 = hi - 0.6180339887 * (hi - lo)
            t2 = lo + 0.6180339887 * (hi - lo)
            f1 = _point_gap(a + (b - a) * t1, r, pos_b, rot_b, type_b, size_b)
            f2 = _point_gap(a + (b - a) * t2, r, pos_b, rot_b, type_b, size_b)
            best = wp.min(best, wp.min(f1, f2))
            if f1 < f2:
                hi = t2
            else:
                lo = t1
    return best


@wp.kernel
def _body_part_distance(
    xpos: wp.array2d(dtype=wp.vec3),
    xmat: wp.array2d(dtype=wp.mat33),
    object_body: int,
    geom_body: wp.array(dtype=int),
    geom_type: wp.array(dtype=int),
    geom_size: wp.array(dtype=wp.vec3),
    geom_pos: wp.array(dtype=wp.vec3),
    geom_rot: wp.array(dtype=wp.mat33),
    geom_start: wp.array(dtype=int),
    geom_rbound: wp.array(dtype=float),
    prim_type: wp.array(dtype=int),
    prim_size: wp.array(dtype=wp.vec3),
    prim_pos: wp.array(dtype=wp.vec3),
    prim_rot: wp.array(dtype=wp.mat33),
    prim_start: wp.array(dtype=int),
    prim_rbound: wp.array(dtype=float),
    iterations: int,
    exact_within: float,
    out: wp.array3d(dtype=float),
):
    w, b, p = wp.tid()
    opos = xpos[w, object_body]
    orot = xmat[w, object_body]
    best = wp.float32(1.0e6)
    for g in range(geom_start[b], geom_start[b + 1]):
        bid = geom_body[g]
        gpos = xpos[w, bid] + xmat[w, bid] * geom_pos[g]
        grot = xmat[w, bid] * geom_rot[g]
        for k in range(prim_start[p], prim_start[p + 1]):
            ppos = opos + orot * prim_pos[k]
            prot = orot * prim_rot[k]
            x = gpos
            for _ in range(iterations):
                q = _project(x, ppos, prot, prim_type[k], prim_size[k])
                x = _project(q, gpos, grot, geom_type[g], geom_size[g])
            q = _project(x, ppos, prot, prim_type[k], prim_size[k])
            best = wp.min(best, wp.length(x - q))
            # Between two boxes, or a box and a capsule, a nearest pair lies on an edge (or
            # the capsule axis) of one of them: the segment searches find it exactly where
            # the projections zig-zag slowly (nearly parallel faces or edges).
            # Only where precision matters (labels at 1 cm, the penalty at delta = 5 cm):
            # pairs whose bounding spheres are farther apart keep the projections' value.
            gt, gs = geom_type[g], geom_size[g]
            pt, ps = prim_type[k], prim_size[k]
            if wp.length(gpos - ppos) - geom_rbound[g] - prim_rbound[k] < exact_within:
                best = wp.min(best, _segment_gap(gpos, grot, gt, gs, ppos, prot, pt, ps))
                best = wp.min(best, _segment_gap(ppos, prot, pt, ps, gpos, grot, gt, gs))
    out[w, b, p] = best


def _quat_mat(q: Sequence[float]) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=np.float64))
    return m.reshape(3, 3)


class BodyPartDistance:
    """d(b, p) of every world, (N, B, P) metres (0 where the solids overlap), refreshed by
    ``compute`` (the env registers it with the physics step)."""

    def __init__(
        self,
        sim: Simulator,
        obj: ObjectCfg,
        contact_bodies: Sequence[str],
        body_geoms: Mapping[str, Sequence[str]],
        iterations: int = DEFAULT_ITERATIONS,
        exact_within: float = EXACT_WITHIN,
    ) -> None:
        mjm: mujoco.MjModel = sim.mj_model
        self.sim = sim
        self.bodies = tuple(contact_bodies)
        self.parts = obj.part_names
        self.iterations = int(iterations)
        self.exact_within = float(exact_within)
        rows: list[tuple[int, int, np.ndarray, np.ndarray, np.ndarray, float]] = []
        start = [0]
        for b in self.bodies:
            if b not in body_geoms:
                raise ContactMimicError(f"no collision geoms listed for contact body '{b}'")
            for g in geom_ids(mjm, body_geoms[b]):
                t = int(mjm.geom_type[g])
                if t not in (_SPHERE, _CAPSULE, _CYLINDER, _BOX):
                    raise ContactMimicError(
                        f"geom '{mjm.geom(g).name}' of body '{b}' is a "
                        f"{mujoco.mjtGeom(t).name}; d(b, p) handles sphere, capsule, cylinder "
                        "and box geoms")
                rows.append((int(mjm.geom_bodyid[g]), t, mjm.geom_size[g].copy(),
                             mjm.geom_pos[g].copy(), _quat_mat(mjm.geom_quat[g]),
                             float(mjm.geom_rbound[g])))
            start.append(len(rows))
        body = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, obj.name)
        if body < 0:
            raise ContactMimicError(f"object body '{obj.name}' is not in the scene")
        self.object_body = int(body)
        # The part primitives as compiled (types, sizes and poses in the object body frame).
        part_geoms = part_geom_ids(mjm, obj)
        prims: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float]] = []
        pstart = [0]
        for part in self.parts:
            for g in part_geoms[part]:
                t = int(mjm.geom_type[g])
                if t not in _PART_TYPES.values() or int(mjm.geom_bodyid[g]) != body:
                    raise ContactMimicError(
                        f"part geom '{mjm.geom(g).name}' must be a primitive of body "
                        f"'{obj.name}' for d(b, p)")
                prims.append((t, mjm.geom_size[g].copy(), mjm.geom_pos[g].copy(),
                              _quat_mat(mjm.geom_quat[g]), float(mjm.geom_rbound[g])))
            pstart.append(len(prims))
        dev = sim.wp_device

        def arr(values: object, dtype: object) -> wp.array:
            return wp.array(np.asarray(values), dtype=dtype, device=dev)

        self._geom = (
            arr([r[0] for r in rows], int),
            arr([r[1] for r in rows], int),
            arr(np.stack([r[2] for r in rows]).astype(np.float32), wp.vec3),
            arr(np.stack([r[3] for r in rows]).astype(np.float32), wp.vec3),
            arr(np.stack([r[4] for r in rows]).astype(np.float32), wp.mat33),
            arr(start, int),
            arr(np.array([r[5] for r in rows], dtype=np.float32), float),
        )
        self._prim = (
            arr([r[0] for r in prims], int),
            arr(np.stack([r[1] for r in prims]).astype(np.float32), wp.vec3),
            arr(np.stack([r[2] for r in prims]).astype(np.float32), wp.vec3),
            arr(np.stack([r[3] for r in prims]).astype(np.float32), wp.mat33),
            arr(pstart, int),
            arr(np.array([r[4] for r in prims], dtype=np.float32), float),
        )
        n = sim.num_worlds
        self._out = wp.full((n, len(self.bodies), len(self.parts)), 1.0e6, dtype=float,
                            device=dev)
        self.value: torch.Tensor = wp.to_torch(self._out)
        """(N, B, P) the last computed d(b, p), a zero-copy view (updated in place)."""

    def compute(self) -> None:
        """Launch the kernel on the current warp stream (inside the physics step)."""
        d = self.sim.wp_data
        wp.launch(
            _body_part_distance,
            dim=self._out.shape,
            inputs=[d.xpos, d.xmat, self.object_body, *self._geom, *self._prim,
                    self.iterations, self.exact_within],
            outputs=[self._out],
        )
