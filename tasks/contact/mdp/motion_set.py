"""A set of motions in one scene: which entities the scene holds for the objects of all
motions, and where each motion's label columns are among them.

Objects of different motions that are the same object (same geometry, physics and kind;
only the pose may differ) become one entity, placed at the pose of the motion a world
follows, so memory and step cost stay flat in the number of motions sharing an object.
Different objects that share a name get a numbered entity name (``chair``, ``chair_2``).

Each motion's labels keep their own columns: the (body, part) arrays a world sees
(``mdp/motion_contacts.py``) are the columns of its motion's objects, in the motion's own
order, padded to the widest motion (``num_slots``) with columns that never touch.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from contactmimic.errors import ClipFormatError
from contactmimic.objects.parts import IDENTITY_QUAT, ObjectCfg


def _shape_key(obj: ObjectCfg) -> ObjectCfg:
    """``obj`` without its pose and name: equal keys are the same object."""
    return dataclasses.replace(obj, name="o", pos=(0.0, 0.0, 0.0), quat=IDENTITY_QUAT)


def _same_object(a: ObjectCfg, b: ObjectCfg) -> bool:
    ka, kb = _shape_key(a), _shape_key(b)
    return ka == kb and ka.parts == kb.parts


@dataclass(frozen=True)
class MotionSetLayout:
    """The entities of a motion set's scene and each motion's objects among them."""

    entities: tuple[ObjectCfg, ...]
    """The scene's objects (entity names unique), compiled at the first user's pose."""
    entity_of: tuple[tuple[int, ...], ...]
    """Per motion: the entity index of each of its objects, in the motion's object order."""
    poses: tuple[tuple[tuple[float, ...], ...], ...]
    """Per motion: the pose (position, quaternion w, x, y, z) of each of its objects."""
    columns: tuple[tuple[int, ...], ...]
    """Per motion: the scene columns (entity parts laid side by side) of its label columns,
    padded with -1 (a column that never touches) to ``num_slots``."""
    num_slots: int
    """The label columns every world sees: the most parts of any motion."""

    def active(self, motion: int) -> tuple[bool, ...]:
        """Per entity: whether ``motion`` uses it."""
        return tuple(e in self.entity_of[motion] for e in range(len(self.entities)))


def layout_motion_set(motion_objects: Sequence[Sequence[ObjectCfg]],
                      motion_names: Sequence[str]) -> MotionSetLayout:
    """The scene of the motions whose objects are ``motion_objects`` (per motion, in the
    order of its clip's label columns)."""
    entities: list[ObjectCfg] = []
    entity_of: list[tuple[int, ...]] = []
    for objects, name in zip(motion_objects, motion_names, strict=True):
        if not objects:
            raise ClipFormatError(
                f"motion {name} has no object; every motion of a set needs a labelled clip "
                "with its object (tools/import_humoto.py)")
        used: list[int] = []
        for obj in objects:
            match = next((i for i, e in enumerate(entities)
                          if i not in used and _same_object(e, obj)), None)
            if match is None:
                taken = {e.name for e in entities}
                entity_name, k = obj.name, 2
                while entity_name in taken:
                    entity_name, k = f"{obj.name}_{k}", k + 1
                entities.append(dataclasses.replace(obj, name=entity_name))
                match = len(entities) - 1
            used.append(match)
        entity_of.append(tuple(used))
    starts, total = [], 0
    for e in entities:
        starts.append(total)
        total += len(e.part_names)
    raw = [[starts[i] + j for i in used for j in range(len(entities[i].part_names))]
           for used in entity_of]
    slots = max(len(c) for c in raw)
    columns = tuple(tuple(c + [-1] * (slots - len(c))) for c in raw)
    poses = tuple(tuple((*o.pos, *o.quat) for o in objects) for objects in motion_objects)
    return MotionSetLayout(entities=tuple(entities), entity_of=tuple(entity_of), poses=poses,
                           columns=columns, num_slots=slots)
