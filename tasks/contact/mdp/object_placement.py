"""Where a contact command puts the scene's objects at an episode start, per world: the
entity its motion moves at the pose the followed track has at the current frame, the
others at their pose in that motion, at rest; parked out of reach where the motion does
not use them or the episode removes them (``ObjectView.write_pose_or_park``: no model
rebuild). A single clip is a motion set of one: every world follows motion 0."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from contactmimic.sim.object_view import ObjectView


class ObjectPlacement:
    """The scene's entities and where each motion has them."""

    def __init__(self, entities: Sequence[ObjectView], track: torch.Tensor,
                 moving: torch.Tensor, static_poses: torch.Tensor, active: torch.Tensor,
                 removable: torch.Tensor) -> None:
        """``track`` (rows, 7) the moving entity's pose per row of the stacked reference
        arrays; per motion ``moving`` (M,) the entity it moves, ``static_poses`` (M, E, 7)
        where it has each entity, ``active`` (M, E) the entities it uses; ``removable``
        (E,) the entities the removal augmentation parks."""
        self.entities = tuple(entities)
        self.track = track
        self.moving = moving
        self.static_poses = static_poses
        self.active = active
        self.removable = removable
        moved = set(moving.tolist())
        self._only_moving = self.entities[moved.pop()] if len(moved) == 1 else None

    @classmethod
    def of_clip(cls, entities: Sequence[ObjectView], moving: ObjectView, track: torch.Tensor,
                removable: Sequence[str]) -> ObjectPlacement:
        """One motion: ``moving`` on ``track``, the other entities at their compiled pose,
        the ``removable`` ones (names) parked by the removal augmentation."""
        entities = tuple(entities)
        dev = track.device
        static = torch.stack([e.default_pose.to(dev) for e in entities])[None]
        return cls(entities, track,
                   torch.tensor([entities.index(moving)], device=dev), static,
                   torch.ones(1, len(entities), dtype=torch.bool, device=dev),
                   torch.tensor([e.name in removable for e in entities], device=dev))

    def write(self, env_mask: torch.Tensor, motion: torch.Tensor, frame: torch.Tensor,
              removed: torch.Tensor) -> None:
        """The entities of the worlds in ``env_mask``: ``motion`` (N,) each world's,
        ``frame`` (N,) its row of the track, ``removed`` (N,) bool its removal."""
        track = self.track[frame]
        for e, view in enumerate(self.entities):
            moving = (self.moving[motion] == e)[:, None]
            pose = torch.where(moving, track, self.static_poses[motion, e])
            parked = ~self.active[motion, e] | (removed & self.removable[e])
            view.write_pose_or_park(env_mask, pose, parked)

    def pose_w(self, motion: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per world: the position and orientation of the entity its motion moves."""
        if self._only_moving is not None:
            return self._only_moving.pose_w
        index = self.moving[motion]
        pos = torch.stack([e.pos_w for e in self.entities], 1)
        quat = torch.stack([e.quat_w for e in self.entities], 1)
        rows = torch.arange(len(index), device=index.device)
        return pos[rows, index], quat[rows, index]

    def park_apart(self, spacing_m: float = 5.0) -> None:
        """Park the free entities apart from each other (``spacing_m`` along y each)."""
        for e, view in enumerate(self.entities):
            if not view.fixed:
                view.park_pose = view.park_pose + torch.tensor(
                    [0.0, spacing_m * e, 0.0, 0.0, 0.0, 0.0, 0.0], device=view.park_pose.device)
