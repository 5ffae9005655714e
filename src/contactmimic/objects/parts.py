"""Object descriptions: rigid objects made of MuJoCo primitives grouped into semantic parts.

An object is described once, as data (:class:`ObjectCfg`); the same description gives the
MJCF body (``objects.mjcf``), the analytic distance of a point to a part's surface
(``objects.distance``) and the inflated variant used by the inflated-geometry augmentation
(:meth:`ObjectCfg.inflated`).

Conventions (MuJoCo's): lengths in metres, quaternions ``(w, x, y, z)``, sizes as MuJoCo's
``size`` attribute takes them:

* ``box``: half-sizes ``(hx, hy, hz)``;
* ``capsule``: ``(radius, half_length)`` of the cylindrical segment along local z;
* ``cylinder``: ``(radius, half_length)`` along local z;
* ``sphere``: ``(radius,)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    import numpy as np

from contactmimic.errors import ContactMimicError

GeomType = Literal["box", "capsule", "cylinder", "sphere"]
GEOM_TYPES: tuple[GeomType, ...] = ("box", "capsule", "cylinder", "sphere")
_SIZE_LEN: dict[str, int] = {"box": 3, "capsule": 2, "cylinder": 2, "sphere": 1}

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
IDENTITY_QUAT: Quat = (1.0, 0.0, 0.0, 0.0)


def _vec(values: Sequence[float] | np.ndarray, n: int, what: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if len(out) != n:
        raise ContactMimicError(f"{what} needs {n} numbers, got {len(out)}: {out}")
    return out


def as_vec3(values: Sequence[float] | np.ndarray, what: str = "vector") -> Vec3:
    """``values`` as a 3-tuple of floats (raises ContactMimicError otherwise)."""
    x, y, z = _vec(values, 3, what)
    return (x, y, z)


def as_quat(q: Sequence[float] | np.ndarray, what: str = "quaternion") -> Quat:
    """``q`` (w, x, y, z) normalised to a unit 4-tuple of floats."""
    w, x, y, z = _vec(q, 4, what)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n < 1e-9:
        raise ContactMimicError(f"{what} is a zero quaternion; pass (w, x, y, z) of norm 1")
    return (w / n, x / n, y / n, z / n)


@dataclass(frozen=True)
class PrimitiveGeom:
    """One MuJoCo primitive in the object frame."""

    type: GeomType
    size: tuple[float, ...]
    """MuJoCo size: box half-sizes (3), capsule/cylinder (radius, half-length), sphere (r,)."""
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = IDENTITY_QUAT
    """Orientation (w, x, y, z) in the object frame; normalised on construction."""

    def __post_init__(self) -> None:
        if self.type not in _SIZE_LEN:
            raise ContactMimicError(
                f"unknown primitive type '{self.type}'; use one of {', '.join(GEOM_TYPES)}"
            )
        size = _vec(self.size, _SIZE_LEN[self.type], f"{self.type} size")
        if any(s <= 0.0 for s in size):
            raise ContactMimicError(f"{self.type} size must be positive, got {size}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "pos", as_vec3(self.pos, "geom pos"))
        object.__setattr__(self, "quat", as_quat(self.quat, "geom quat"))

    def inflated(self, delta: float) -> PrimitiveGeom:
        """This primitive grown outward by ``delta`` (m) on every side.

        * box: half-sizes + delta (faces move out by exactly delta; the corners stay sharp,
          so near an edge or corner the clearance grows by at least delta);
        * capsule: radius + delta, i.e. the exact offset surface (every point of the
          surface moves out by delta; the half-length of the segment is unchanged, since
          growing it would add 2 * delta at the end caps);
        * cylinder: radius + delta and half-length + delta (exact on the flat faces and the
          side, sharp rim);
        * sphere: radius + delta.
        """
        if delta < 0.0:
            raise ContactMimicError(f"inflation delta must be >= 0, got {delta}")
        if self.type == "box":
            size = tuple(s + delta for s in self.size)
        elif self.type == "capsule":
            size = (self.size[0] + delta, self.size[1])
        elif self.type == "cylinder":
            size = (self.size[0] + delta, self.size[1] + delta)
        else:
            size = (self.size[0] + delta,)
        return replace(self, size=size)

    def shrunk(self, delta: float) -> PrimitiveGeom:
        """This primitive with every face moved in by ``delta`` (m): the inverse of
        ``inflated`` (a box's half-sizes, a capsule's radius, a cylinder's radius and
        half-length, a sphere's radius less ``delta``)."""
        if delta < 0.0:
            raise ContactMimicError(f"shrink delta must be >= 0, got {delta}")
        if self.type == "box":
            size = tuple(s - delta for s in self.size)
        elif self.type == "capsule":
            size = (self.size[0] - delta, self.size[1])
        elif self.type == "cylinder":
            size = (self.size[0] - delta, self.size[1] - delta)
        else:
            size = (self.size[0] - delta,)
        if min(size) <= 0.0:
            raise ContactMimicError(f"a {self.type} of size {self.size} cannot shrink by {delta} m")
        return replace(self, size=size)

    @property
    def volume(self) -> float:
        """Volume in m^3 (as MuJoCo computes it for the geom's mass)."""
        s = self.size
        if self.type == "box":
            return 8.0 * s[0] * s[1] * s[2]
        if self.type == "capsule":
            return math.pi * s[0] ** 2 * (2.0 * s[1]) + 4.0 / 3.0 * math.pi * s[0] ** 3
        if self.type == "cylinder":
            return math.pi * s[0] ** 2 * (2.0 * s[1])
        return 4.0 / 3.0 * math.pi * s[0] ** 3

    @property
    def padded_size(self) -> Vec3:
        """``size`` padded with zeros to 3 numbers (the layout of ``PartGeometry``)."""
        s = (*self.size, 0.0, 0.0)
        return (s[0], s[1], s[2])


@dataclass(frozen=True)
class ObjectCfg:
    """A rigid object: semantic parts made of primitives, its world pose and physics.

    ``pos``/``quat`` are the initial world pose of a free object, or the pose of a fixed
    one (fixed objects are mocap bodies: code may move them per world by writing
    ``mocap_pos``/``mocap_quat``). ``mass`` is used for free objects only; the geoms share
    one density so that the body's total mass is ``mass``.
    """

    name: str
    kind: str
    """What the object is ("chair", "table", "whiteboard", "box", ...)."""
    parts: dict[str, tuple[PrimitiveGeom, ...]] = field(hash=False)
    """Semantic part name -> its geoms (in the object frame), in a fixed order."""
    fixed: bool = True
    mass: float = 1.0
    friction: float = 0.8
    """Sliding friction of every geom (torsional 0.005, rolling 0.0001, like the floor)."""
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = IDENTITY_QUAT

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise ContactMimicError(
                f"object name '{self.name}' must be non-empty and contain no '/'"
            )
        if not self.parts:
            raise ContactMimicError(f"object '{self.name}' has no parts; give at least one")
        parts: dict[str, tuple[PrimitiveGeom, ...]] = {}
        for part, geoms in self.parts.items():
            if not part or "/" in part:
                raise ContactMimicError(
                    f"part name '{part}' of '{self.name}' must be non-empty and contain no '/'"
                )
            geoms = tuple(geoms)
            if not geoms:
                raise ContactMimicError(f"part '{part}' of '{self.name}' has no geoms")
            parts[part] = geoms
        object.__setattr__(self, "parts", parts)
        if not self.fixed and self.mass <= 0.0:
            raise ContactMimicError(f"free object '{self.name}' needs mass > 0, got {self.mass}")
        if self.friction <= 0.0:
            raise ContactMimicError(f"object '{self.name}' needs friction > 0")
        object.__setattr__(self, "pos", as_vec3(self.pos, "object pos"))
        object.__setattr__(self, "quat", as_quat(self.quat, "object quat"))

    @property
    def part_names(self) -> tuple[str, ...]:
        """Part names in definition order (the order of the label and distance axes)."""
        return tuple(self.parts)

    @property
    def volume(self) -> float:
        """Sum of the geoms' volumes (overlaps counted twice, as MuJoCo's mass does)."""
        return sum(g.volume for geoms in self.parts.values() for g in geoms)

    def part(self, name: str) -> tuple[PrimitiveGeom, ...]:
        """The geoms of part ``name``."""
        try:
            return self.parts[name]
        except KeyError:
            raise ContactMimicError(
                f"object '{self.name}' has no part '{name}'; parts: {', '.join(self.parts)}"
            ) from None

    def inflated(self, part: str | Sequence[str], delta: float) -> ObjectCfg:
        """A copy with the geoms of ``part`` (one name or several) grown by ``delta`` (m)
        on every side (see :meth:`PrimitiveGeom.inflated`); other parts unchanged."""
        names = (part,) if isinstance(part, str) else tuple(part)
        for n in names:
            self.part(n)  # validates
        parts = {
            p: tuple(g.inflated(delta) for g in geoms) if p in names else geoms
            for p, geoms in self.parts.items()
        }
        return replace(self, parts=parts)

    def with_pose(self, pos: Sequence[float], quat: Sequence[float] = IDENTITY_QUAT) -> ObjectCfg:
        """A copy placed at world pose ``pos``/``quat``."""
        return replace(self, pos=as_vec3(pos, "object pos"), quat=as_quat(quat, "object quat"))


def qualified_part_names(objects: Sequence[ObjectCfg]) -> tuple[str, ...]:
    """The (body, part) columns of a scene of ``objects``: the part names of a single
    object, ``entity/part`` for several."""
    if len(objects) == 1:
        return tuple(objects[0].part_names)
    return tuple(f"{o.name}/{p}" for o in objects for p in o.part_names)
