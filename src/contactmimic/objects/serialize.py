"""ObjectCfg <-> JSON-friendly dicts, so a clip carries the exact geometry of its object
(``metadata["object"]``) and the env rebuilds it without knowing how it was made."""

from __future__ import annotations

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
