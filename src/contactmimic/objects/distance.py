"""Analytic, batched distance from points to the surface of object parts (pure torch).

The distance of a point to a part is the minimum over the part's primitives of the
**signed** distance to the primitive's surface: positive outside, 0 on the surface,
negative inside (minus the depth below the nearest face). For a part made of several
overlapping primitives, a point inside the union gets the most negative value (its depth
in the primitive it is deepest in) — exact outside the union, a lower bound of the depth
inside. Use ``distance.clamp(min=0)`` for an unsigned "gap" that is 0 on contact.

Every primitive is exact: box (the box SDF), capsule (|p - segment| - r), cylinder (the
capped-cylinder SDF) and sphere. No loop runs over points or geoms: the primitives of an
object are stacked once (:func:`build_part_geometry`) and evaluated together, so the call
is a fixed sequence of tensor ops (CUDA-graph friendly).

Shapes: ``points`` (..., 3) in the world frame; ``obj_pos`` (..., 3) and ``obj_quat``
(..., 4) (w, x, y, z) the object's world pose, broadcastable against ``points`` (e.g.
points (N, B, 3) with poses (N, 1, 3)/(N, 1, 4)).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from contactmimic.errors import ContactMimicError
from contactmimic.objects.parts import ObjectCfg
from contactmimic.utils.math import matrix_apply_inverse, quat_apply_inverse, quat_to_matrix

_TYPE_CODE: dict[str, int] = {"box": 0, "capsule": 1, "cylinder": 2, "sphere": 3}


# Kept under this name for the objects package's public API.
quat_rotate_inverse = quat_apply_inverse


def primitive_sdf(p: torch.Tensor, types: torch.Tensor, sizes: torch.Tensor,
                  present: Sequence[int] | None = None) -> torch.Tensor:
    """Signed distance of points ``p`` (..., G, 3), each in its primitive's frame, to
    primitives ``types`` (G,) (codes box 0, capsule 1, cylinder 2, sphere 3) of padded
    MuJoCo sizes ``sizes`` (G, 3). ``present``: the codes ``types`` holds, known when the
    primitives are stacked (only their distances are computed); None: every code. Returns
    (..., G)."""
    codes = sorted(_TYPE_CODE.values() if present is None else set(present))
    s0, s1 = sizes[:, 0], sizes[:, 1]
    values = {c: _SDF[c](p, s0, s1, sizes) for c in codes}
    out = values[codes[-1]]
    for c in reversed(codes[:-1]):
        out = torch.where(types == c, values[c], out)
    return out


def _box(p: torch.Tensor, s0: torch.Tensor, s1: torch.Tensor,
         sizes: torch.Tensor) -> torch.Tensor:
    q = p.abs() - sizes
    return q.clamp(min=0.0).norm(dim=-1) + q.amax(dim=-1).clamp(max=0.0)


def _capsule(p: torch.Tensor, s0: torch.Tensor, s1: torch.Tensor,
             sizes: torch.Tensor) -> torch.Tensor:
    """Segment along z, half-length s1, radius s0."""
    zc = torch.maximum(torch.minimum(p[..., 2], s1), -s1)
    return torch.stack((p[..., 0], p[..., 1], p[..., 2] - zc), dim=-1).norm(dim=-1) - s0


def _cylinder(p: torch.Tensor, s0: torch.Tensor, s1: torch.Tensor,
              sizes: torch.Tensor) -> torch.Tensor:
    """Radius s0, half-length s1."""
    zero = p.new_zeros(())
    dxy = p[..., :2].norm(dim=-1) - s0
    dz = p[..., 2].abs() - s1
    return torch.minimum(torch.maximum(dxy, dz), zero) + torch.stack(
        (dxy.clamp(min=0.0), dz.clamp(min=0.0)), dim=-1
    ).norm(dim=-1)


def _sphere(p: torch.Tensor, s0: torch.Tensor, s1: torch.Tensor,
            sizes: torch.Tensor) -> torch.Tensor:
    return p.norm(dim=-1) - s0


_SDF = {0: _box, 1: _capsule, 2: _cylinder, 3: _sphere}
"""The signed distance of each primitive type code."""


@dataclass(frozen=True)
class PartGeometry:
    """The primitives of some parts of one object, stacked on a device.

    ``types`` (G,), ``sizes`` (G, 3), ``pos`` (G, 3), ``quat`` (G, 4): the G primitives in
    the object frame; ``part_index`` (P, Gmax) indexes the primitives of part p (padded,
    ``part_mask`` False at the padding). Build it with :func:`build_part_geometry`.
    """

    part_names: tuple[str, ...]
    types: torch.Tensor
    sizes: torch.Tensor
    pos: torch.Tensor
    quat: torch.Tensor
    part_index: torch.Tensor
    part_mask: torch.Tensor
    type_codes: tuple[int, ...] = tuple(_TYPE_CODE.values())
    """The codes ``types`` holds (only their distances are computed)."""
    padded: bool = True
    """Whether ``part_mask`` has padding (False: every part has Gmax primitives)."""
    rot: torch.Tensor | None = None
    """(G, 3, 3) the rotation matrices of ``quat`` (None: built at each call)."""

    @property
    def num_parts(self) -> int:
        return len(self.part_names)

    def part_id(self, part: str) -> int:
        try:
            return self.part_names.index(part)
        except ValueError:
            raise ContactMimicError(
                f"no part '{part}' in this geometry; parts: {', '.join(self.part_names)}"
            ) from None

    def geom_distance(
        self, points: torch.Tensor, obj_pos: torch.Tensor, obj_quat: torch.Tensor
    ) -> torch.Tensor:
        """(..., G) signed distance of each point to each primitive's surface."""
        p_obj = quat_apply_inverse(obj_quat, points - obj_pos)  # (..., 3) object frame
        sizes = self.sizes.to(points.dtype)
        rel = p_obj.unsqueeze(-2) - self.pos.to(points.dtype)  # (..., G, 3)
        if self.rot is not None and self.rot.dtype == points.dtype:
            p_geom = matrix_apply_inverse(self.rot, rel)
        else:
            p_geom = quat_apply_inverse(self.quat.to(points.dtype), rel)
        return primitive_sdf(p_geom, self.types, sizes, self.type_codes)

    def distance(
        self, points: torch.Tensor, obj_pos: torch.Tensor, obj_quat: torch.Tensor
    ) -> torch.Tensor:
        """(..., P) signed distance of each point to the surface of each part."""
        d = self.geom_distance(points, obj_pos, obj_quat)  # (..., G)
        per_part = d[..., self.part_index]  # (..., P, Gmax)
        if self.padded:
            per_part = per_part.masked_fill(~self.part_mask, float("inf"))
        return per_part.amin(dim=-1)


def build_part_geometry(
    obj: ObjectCfg,
    parts: Sequence[str] | None = None,
    device: torch.device | str = "cpu",
    dtype: torch.dtype = torch.float32,
) -> PartGeometry:
    """Stack the primitives of ``parts`` (default: all, in ``obj.part_names`` order) of
    ``obj`` on ``device``; the result's distance axis follows that part order."""
    names = obj.part_names if parts is None else tuple(parts)
    if not names:
        raise ContactMimicError("build_part_geometry needs at least one part")
    types: list[int] = []
    sizes: list[tuple[float, float, float]] = []
    pos: list[tuple[float, float, float]] = []
    quat: list[tuple[float, float, float, float]] = []
    groups: list[list[int]] = []
    for name in names:
        idx = []
        for g in obj.part(name):
            idx.append(len(types))
            types.append(_TYPE_CODE[g.type])
            sizes.append(g.padded_size)
            pos.append(g.pos)
            quat.append(g.quat)
        groups.append(idx)
    gmax = max(len(i) for i in groups)
    index = [i + [0] * (gmax - len(i)) for i in groups]
    mask = [[True] * len(i) + [False] * (gmax - len(i)) for i in groups]
    quats = torch.tensor(quat, dtype=dtype, device=device)
    return PartGeometry(
        part_names=names,
        types=torch.tensor(types, dtype=torch.long, device=device),
        sizes=torch.tensor(sizes, dtype=dtype, device=device),
        pos=torch.tensor(pos, dtype=dtype, device=device),
        quat=quats,
        part_index=torch.tensor(index, dtype=torch.long, device=device),
        part_mask=torch.tensor(mask, dtype=torch.bool, device=device),
        type_codes=tuple(sorted(set(types))),
        padded=not all(all(row) for row in mask),
        rot=quat_to_matrix(quats),
    )


def part_surface_distance(
    points: torch.Tensor,
    obj: ObjectCfg,
    part: str,
    obj_pos: torch.Tensor,
    obj_quat: torch.Tensor,
) -> torch.Tensor:
    """(...,) signed distance (m; > 0 outside, < 0 inside) from world ``points`` (..., 3)
    to the surface of ``part`` of ``obj`` at world pose ``obj_pos``/``obj_quat``.

    Builds the stacked geometry on every call; in an env step build a
    :class:`PartGeometry` once and call its ``distance``."""
    geo = build_part_geometry(obj, (part,), device=points.device, dtype=points.dtype)
    return geo.distance(points, obj_pos, obj_quat)[..., 0]
