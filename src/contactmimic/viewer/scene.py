"""The 3D scene on the page: MuJoCo bodies as viser frames holding their geoms, the
reference keypoints, and one commanded / one actual contact marker per contact body."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import trimesh

from contactmimic.objects.mjcf import geom_name
from contactmimic.objects.parts import ObjectCfg

if TYPE_CHECKING:
    from contactmimic.viewer.policy_session import WorldState

DRAWN_GROUPS = (0, 1, 2)
"""Geom groups drawn: the scene and object (0) and the robot's visual primitives (1);
group 3 holds the collision geoms, which would double every limb."""

KEYPOINT_RGB = (30, 200, 70)
COMMANDED_RGB = (250, 200, 20)
TOUCHING_RGB = (230, 30, 30)


def geom_mesh(model: mujoco.MjModel, g: int) -> trimesh.Trimesh | None:
    """A triangle mesh of geom ``g`` in its own frame (MuJoCo size conventions), or None
    for a plane (the floor is drawn as a grid)."""
    kind, size = int(model.geom_type[g]), model.geom_size[g]
    t = mujoco.mjtGeom
    if kind == t.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * size)
    if kind == t.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=float(size[0]))
    if kind == t.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * float(size[1]), radius=float(size[0]),
                                        count=[12, 12])
    if kind == t.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=float(size[0]), height=2.0 * float(size[1]),
                                         sections=16)
    if kind == t.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.apply_scale(size)
        return mesh
    if kind == t.mjGEOM_MESH:
        k = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[k]), int(model.mesh_vertnum[k])
        f0, nf = int(model.mesh_faceadr[k]), int(model.mesh_facenum[k])
        return trimesh.Trimesh(model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf],
                               process=False)
    return None


def drawn_geoms(model: mujoco.MjModel) -> dict[int, list[int]]:
    """Body id -> its geoms that the page shows."""
    out: dict[int, list[int]] = {}
    for g in range(model.ngeom):
        if int(model.geom_group[g]) in DRAWN_GROUPS and _visible(model, g):
            out.setdefault(int(model.geom_bodyid[g]), []).append(g)
    return out


def _visible(model: mujoco.MjModel, g: int) -> bool:
    return int(model.geom_type[g]) != mujoco.mjtGeom.mjGEOM_PLANE and model.geom_rgba[g, 3] > 0


class MujocoScene:
    """Draws one MuJoCo world; ``update`` moves the body frames (one message per body)."""

    def __init__(self, server: Any, model: mujoco.MjModel,  # Any: viser's
                 contact_bodies: Sequence[str] = ()) -> None:
        self.server = server
        scene = server.scene
        scene.add_grid("/floor", width=8.0, height=8.0, cell_size=0.5, plane="xy")
        self.body_frames: dict[int, Any] = {}
        # Bodies welded to the world (the floor, a fixed object) are placed once, by the
        # first update; only the others are moved at every step.
        self.moving = {int(b) for b in range(model.nbody) if int(model.body_weldid[b]) != 0}
        self._placed = False
        for body, geoms in drawn_geoms(model).items():
            name = model.body(body).name or "world"
            frame = scene.add_frame(f"/bodies/{name}", show_axes=False)
            self.body_frames[body] = frame
            for g in geoms:
                mesh = geom_mesh(model, g)
                assert mesh is not None
                rgba = model.geom_rgba[g]
                scene.add_mesh_simple(
                    f"/bodies/{name}/geom_{g}",
                    vertices=np.asarray(mesh.vertices, dtype=np.float32),
                    faces=np.asarray(mesh.faces, dtype=np.uint32),
                    color=tuple(int(255 * c) for c in rgba[:3]),
                    opacity=float(rgba[3]) if rgba[3] < 1.0 else None,
                    position=model.geom_pos[g],
                    wxyz=model.geom_quat[g],
                )
        self.keypoints = scene.add_point_cloud(
            "/keypoints", points=np.zeros((1, 3), dtype=np.float32), colors=KEYPOINT_RGB,
            point_size=0.05, point_shape="circle")
        self.contact_body_ids = [model.body(b).id for b in contact_bodies]
        self.commanded = [
            scene.add_icosphere(f"/contacts/commanded/{b}", radius=0.045, color=COMMANDED_RGB,
                                visible=False)
            for b in contact_bodies
        ]
        self.touching = [
            scene.add_icosphere(f"/contacts/touching/{b}", radius=0.055, color=TOUCHING_RGB,
                                opacity=0.8, visible=False)
            for b in contact_bodies
        ]

    def update(self, state: WorldState, show_keypoints: bool = True) -> None:
        """Move the bodies and markers to ``state`` (a ``WorldState``), in one batch."""
        with self.server.atomic():
            for body, frame in self.body_frames.items():
                if body in self.moving or not self._placed:
                    frame.position = state.xpos[body]
                    frame.wxyz = state.xquat[body]
            self._placed = True
            self.keypoints.points = state.keypoints.astype(np.float32)
            if self.keypoints.visible != show_keypoints:
                self.keypoints.visible = show_keypoints
            if state.commanded is None:
                return
            assert state.touching is not None  # set together with the command
            # A marker is moved only while it shows (each property is one message).
            for i, body in enumerate(self.contact_body_ids):
                pos = state.xpos[body]
                _show(self.commanded[i], bool(state.commanded[i] > 0.5),
                      pos + np.array([0.0, 0.0, 0.14]))
                _show(self.touching[i], bool(state.touching[i]), pos)


def _show(marker: Any, visible: bool, position: np.ndarray) -> None:  # Any: viser's handle
    if visible:
        marker.position = position
    if marker.visible != visible:
        marker.visible = visible


def part_legend_html(model: mujoco.MjModel, obj: ObjectCfg) -> str:
    """One coloured swatch per object part (colours from the part's first geom)."""
    items = []
    for part in obj.part_names:
        rgba = model.geom(geom_name(obj, part, 0)).rgba
        hex_rgb = "#" + "".join(f"{int(255 * c):02x}" for c in rgba[:3])
        items.append(f'<span style="color:{hex_rgb}">&#9632;</span> {part}')
    return f'<div style="font-size:0.85em">{obj.name}: {" &nbsp; ".join(items)}</div>'
