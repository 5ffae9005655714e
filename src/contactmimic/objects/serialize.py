"""ObjectCfg <-> JSON-friendly dicts, so a clip carries the exact geometry of its objects
(``metadata["object"]``, and ``metadata["objects"]`` for a scene of several) and the env
rebuilds them without knowing how they were made."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from contactmimic.errors import ContactMimicError
from contactmimic.objects.parts import ObjectCfg, PrimitiveGeom


def object_to_dict(obj: ObjectCfg) -> dict[str, Any]:
    return {
        "name": obj.name, "kind": obj.kind, "fixed": obj.fixed, "mass": obj.mass,
        "friction": obj.friction, "pos": list(obj.pos), "quat": list(obj.quat),
        "part_order": list(obj.part_names),
        "parts": {
            part: [{"type": g.type, "size": list(g.size), "pos": list(g.pos),
                    "quat": list(g.quat)} for g in geoms]
            for part, geoms in obj.parts.items()
        },
    }


def object_from_dict(data: dict[str, Any]) -> ObjectCfg:
    try:
        parts = {
            part: tuple(PrimitiveGeom(type=g["type"], size=tuple(g["size"]),
                                      pos=tuple(g["pos"]), quat=tuple(g["quat"]))
                        for g in geoms)
            for part, geoms in data["parts"].items()
        }
        order = data.get("part_order", list(parts))
        parts = {p: parts[p] for p in order}
        return ObjectCfg(name=data["name"], kind=data["kind"], parts=parts,
                         fixed=bool(data["fixed"]), mass=float(data["mass"]),
                         friction=float(data["friction"]), pos=tuple(data["pos"]),
                         quat=tuple(data["quat"]))
    except (KeyError, TypeError) as exc:
        raise ContactMimicError(
            f"object description is missing or malformed ({exc!r}); regenerate the clip") from exc


def scene_objects_metadata(objects: Sequence[ObjectCfg], moving: ObjectCfg) -> dict[str, Any]:
    """The clip metadata describing its scene: ``object`` the entity the clip moves (its
    ``object_name`` and ``object_pose``), and with several entities ``objects``, all of
    them in scene order (the clip's label columns are then ``entity/part``)."""
    meta: dict[str, Any] = {"object": object_to_dict(moving)}
    if len(objects) > 1:
        meta["objects"] = [object_to_dict(o) for o in objects]
    return meta


def scene_objects_from_metadata(meta: dict[str, Any]) -> tuple[ObjectCfg, ...]:
    """The objects of a clip's scene, in scene order (``scene_objects_metadata``); empty
    for a clip without an object."""
    if "objects" in meta:
        objects = tuple(object_from_dict(d) for d in meta["objects"])
        names = [o.name for o in objects]
        if len(set(names)) != len(names):
            raise ContactMimicError(
                f"the clip's scene names objects {names} more than once; regenerate the clip")
        return objects
    return (object_from_dict(meta["object"]),) if meta.get("object") else ()
