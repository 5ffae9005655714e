"""The object library: chair, table, whiteboard and box of the ten ContactMimic motions.

Every object frame has +z up and its origin on the floor (z = 0), except the box (origin at
its centre). All sizes are parameters with real-world defaults; every maker takes the world
pose (``pos``, ``quat`` (w, x, y, z)), ``fixed``, ``friction`` and ``mass`` (used when free).
See docs/objects.md for drawings of the frames.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from contactmimic.errors import ContactMimicError
from contactmimic.objects.parts import IDENTITY_QUAT, ObjectCfg, PrimitiveGeom, as_quat, as_vec3


def _box(center: Sequence[float], full: Sequence[float]) -> PrimitiveGeom:
    """An axis-aligned box from its centre and full edge lengths."""
    return PrimitiveGeom(
        "box",
        (full[0] / 2.0, full[1] / 2.0, full[2] / 2.0),
        pos=(center[0], center[1], center[2]),
    )


def _positive(**values: float) -> None:
    for k, v in values.items():
        if v <= 0.0:
            raise ContactMimicError(f"object size '{k}' must be > 0, got {v}")


def _four_legs(
    x_half: float, y_half: float, leg_width: float, inset: float, height: float
) -> tuple[PrimitiveGeom, ...]:
    """Four square legs from the floor to ``height``, ``inset`` in from the given
    half-extents (legs ordered front-left, front-right, back-left, back-right)."""
    cx = x_half - inset - leg_width / 2.0
    cy = y_half - inset - leg_width / 2.0
    if cx <= 0.0 or cy <= 0.0:
        raise ContactMimicError("legs do not fit under the top; make leg_width or inset smaller")
    return tuple(
        _box((sx * cx, sy * cy, height / 2.0), (leg_width, leg_width, height))
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1))
    )


def make_chair(
    name: str = "chair",
    *,
    seat_height: float = 0.45,
    seat_size: tuple[float, float] = (0.45, 0.45),
    seat_thickness: float = 0.04,
    backrest_height: float = 0.45,
    backrest_thickness: float = 0.03,
    leg_width: float = 0.04,
    leg_inset: float = 0.01,
    pos: Sequence[float] = (0.0, 0.0, 0.0),
    quat: Sequence[float] = IDENTITY_QUAT,
    fixed: bool = True,
    mass: float = 5.0,
    friction: float = 0.8,
) -> ObjectCfg:
    """A four-legged chair with a backrest.

    Frame: origin on the floor under the seat centre; +x is the direction a seated person
    faces (the front edge of the seat is at x = +depth/2, the backrest at the back,
    x = -depth/2); +z up. ``seat_size`` = (depth along x, width along y); the seat top is at
    z = ``seat_height``; the backrest rises ``backrest_height`` above the seat top, over
    the full seat width, its front face at x = -depth/2 + backrest_thickness.

    Parts: "seat" (one box), "backrest" (one box), "legs" (four square legs from the floor
    to the underside of the seat).
    """
    depth, width = seat_size
    _positive(
        seat_height=seat_height, depth=depth, width=width, seat_thickness=seat_thickness,
        backrest_height=backrest_height, backrest_thickness=backrest_thickness,
        leg_width=leg_width,
    )  # fmt: skip
    if seat_thickness >= seat_height:
        raise ContactMimicError("chair seat_thickness must be smaller than seat_height")
    seat = _box((0.0, 0.0, seat_height - seat_thickness / 2.0), (depth, width, seat_thickness))
    backrest = _box(
        (-depth / 2.0 + backrest_thickness / 2.0, 0.0, seat_height + backrest_height / 2.0),
        (backrest_thickness, width, backrest_height),
    )
    legs = _four_legs(depth / 2.0, width / 2.0, leg_width, leg_inset, seat_height - seat_thickness)
    return ObjectCfg(
        name=name,
        kind="chair",
        parts={"seat": (seat,), "backrest": (backrest,), "legs": legs},
        fixed=fixed,
        mass=mass,
        friction=friction,
        pos=as_vec3(pos, "object pos"),
        quat=as_quat(quat, "object quat"),
    )


def make_table(
    name: str = "table",
    *,
    height: float = 0.75,
    top_size: tuple[float, float] = (1.2, 0.7),
    top_thickness: float = 0.04,
    leg_width: float = 0.05,
    leg_inset: float = 0.05,
    pos: Sequence[float] = (0.0, 0.0, 0.0),
    quat: Sequence[float] = IDENTITY_QUAT,
    fixed: bool = True,
    mass: float = 20.0,
    friction: float = 0.8,
) -> ObjectCfg:
    """A four-legged table.

    Frame: origin on the floor under the centre of the top; +z up; ``top_size`` = (length
    along x, width along y); the top surface is at z = ``height``.

    Parts: "top" (one box), "legs" (four square legs from the floor to the underside of the
    top, ``leg_inset`` in from its edges).
    """
    length, width = top_size
    _positive(height=height, length=length, width=width, top_thickness=top_thickness,
              leg_width=leg_width)  # fmt: skip
    if top_thickness >= height:
        raise ContactMimicError("table top_thickness must be smaller than height")
    top = _box((0.0, 0.0, height - top_thickness / 2.0), (length, width, top_thickness))
    legs = _four_legs(length / 2.0, width / 2.0, leg_width, leg_inset, height - top_thickness)
    return ObjectCfg(
        name=name,
        kind="table",
        parts={"top": (top,), "legs": legs},
        fixed=fixed,
        mass=mass,
        friction=friction,
        pos=as_vec3(pos, "object pos"),
        quat=as_quat(quat, "object quat"),
    )


def make_whiteboard(
    name: str = "whiteboard",
    *,
    board_size: tuple[float, float] = (1.2, 0.9),
    board_bottom: float = 0.8,
    board_thickness: float = 0.02,
    post_width: float = 0.04,
    post_extra: float = 0.05,
    foot_length: float = 0.6,
    foot_height: float = 0.03,
    pos: Sequence[float] = (0.0, 0.0, 0.0),
    quat: Sequence[float] = IDENTITY_QUAT,
    fixed: bool = True,
    mass: float = 15.0,
    friction: float = 0.8,
) -> ObjectCfg:
    """A whiteboard on a two-post stand.

    Frame: origin on the floor directly below the centre of the writing surface; the
    writing surface is the plane x = 0 and faces -x (a person writing stands at x < 0
    facing +x); +z up. ``board_size`` = (width along y, height along z); the board spans
    z in [board_bottom, board_bottom + height] and x in [0, board_thickness].

    Parts: "board" (the board, one thin box), "frame" (two posts beside the board, from the
    floor to ``post_extra`` above its top, each on a foot running along x).
    """
    width, board_h = board_size
    _positive(width=width, board_h=board_h, board_bottom=board_bottom,
              board_thickness=board_thickness, post_width=post_width,
              foot_length=foot_length, foot_height=foot_height)  # fmt: skip
    xc = board_thickness / 2.0
    board = _box((xc, 0.0, board_bottom + board_h / 2.0), (board_thickness, width, board_h))
    post_h = board_bottom + board_h + post_extra
    frame: list[PrimitiveGeom] = []
    for s in (1.0, -1.0):
        y = s * (width / 2.0 + post_width / 2.0)
        frame.append(_box((xc, y, post_h / 2.0), (post_width, post_width, post_h)))
        frame.append(_box((xc, y, foot_height / 2.0), (foot_length, post_width, foot_height)))
    return ObjectCfg(
        name=name,
        kind="whiteboard",
        parts={"board": (board,), "frame": tuple(frame)},
        fixed=fixed,
        mass=mass,
        friction=friction,
        pos=as_vec3(pos, "object pos"),
        quat=as_quat(quat, "object quat"),
    )


def make_box(
    name: str = "box",
    *,
    size: tuple[float, float, float] = (0.3, 0.3, 0.3),
    mass: float = 2.0,
    pos: Sequence[float] | None = None,
    quat: Sequence[float] = IDENTITY_QUAT,
    fixed: bool = False,
    friction: float = 0.8,
) -> ObjectCfg:
    """A solid box (free by default) with one part, "surface".

    Frame: origin at the box centre, axes along its edges; ``size`` = full edge lengths
    (x, y, z). ``pos`` defaults to (0, 0, size_z / 2): resting on the floor at the origin.
    """
    _positive(size_x=size[0], size_y=size[1], size_z=size[2])
    surface = PrimitiveGeom("box", (size[0] / 2.0, size[1] / 2.0, size[2] / 2.0))
    p = (0.0, 0.0, size[2] / 2.0) if pos is None else pos
    return ObjectCfg(
        name=name,
        kind="box",
        parts={"surface": (surface,)},
        fixed=fixed,
        mass=mass,
        friction=friction,
        pos=as_vec3(p, "object pos"),
        quat=as_quat(quat, "object quat"),
    )


OBJECT_MAKERS: dict[str, Callable[..., ObjectCfg]] = {
    "chair": make_chair,
    "table": make_table,
    "whiteboard": make_whiteboard,
    "box": make_box,
}
"""Object kind -> maker (each callable with no arguments for the default object); more
kinds come from ``register_object`` and the ``contactmimic.objects`` entry-point group."""

OBJECT_ENTRY_POINT_GROUP = "contactmimic.objects"
"""Packages outside the checkout add object kinds through this entry-point group: each
entry names a module (or a callable) that calls ``register_object`` when loaded, e.g.
``[project.entry-points."contactmimic.objects"] my_objects = "my_pkg.objects"``."""

_plugins_loaded = False


def register_object(kind: str, maker: Callable[..., ObjectCfg]) -> Callable[..., ObjectCfg]:
    """Add the object kind ``kind`` made by ``maker`` (called with no arguments for the
    default object, keyword arguments for variants). Registering the same maker again is a
    no-op; another maker under a taken kind is an error."""
    if not kind or not callable(maker):
        raise ContactMimicError(f"register_object({kind!r}, ...): give a kind name and a maker")
    if kind in OBJECT_MAKERS and OBJECT_MAKERS[kind] is not maker:
        raise ContactMimicError(
            f"object kind '{kind}' is registered already (by {OBJECT_MAKERS[kind].__module__}."
            f"{OBJECT_MAKERS[kind].__qualname__}); pick another kind name")
    OBJECT_MAKERS[kind] = maker
    return maker


def object_maker(kind: str) -> Callable[..., ObjectCfg]:
    """The maker of ``kind``: the library's, or one registered from outside (entry points
    are loaded on the first call)."""
    global _plugins_loaded
    if not _plugins_loaded:
        _plugins_loaded = True
        from contactmimic.plugins import load_entry_points

        load_entry_points(OBJECT_ENTRY_POINT_GROUP)
    if kind not in OBJECT_MAKERS:
        import difflib

        close = difflib.get_close_matches(kind, list(OBJECT_MAKERS), n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ContactMimicError(
            f"unknown object kind '{kind}'{hint}; known: {', '.join(sorted(OBJECT_MAKERS))} "
            "(add one with contactmimic.objects.register_object)")
    return OBJECT_MAKERS[kind]
