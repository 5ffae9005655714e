"""The object library: rigid objects made of primitives grouped into semantic parts
(chair seat/backrest/legs, table top/legs, whiteboard board/frame, box surface), their
MuJoCo bodies (scene editors) and analytic point-to-part distances. See docs/objects.md."""

from contactmimic.objects.distance import (
    PartGeometry,
    build_part_geometry,
    part_surface_distance,
    primitive_sdf,
    quat_rotate_inverse,
)
from contactmimic.objects.library import (
    OBJECT_ENTRY_POINT_GROUP,
    OBJECT_MAKERS,
    make_box,
    make_chair,
    make_table,
    make_whiteboard,
    object_maker,
    register_object,
)
from contactmimic.objects.mjcf import (
    PARK_POS,
    PART_COLORS,
    free_joint_name,
    geom_name,
    geom_part_map,
    object_body_id,
    object_editor,
    object_mocap_id,
    object_qpos_adr,
    park_pos,
    part_geom_ids,
    set_object_pose,
)
from contactmimic.objects.parts import (
    GEOM_TYPES,
    IDENTITY_QUAT,
    GeomType,
    ObjectCfg,
    PrimitiveGeom,
    as_quat,
    as_vec3,
)
from contactmimic.objects.serialize import object_from_dict, object_to_dict

__all__ = [
    "GEOM_TYPES",
    "IDENTITY_QUAT",
    "OBJECT_ENTRY_POINT_GROUP",
    "OBJECT_MAKERS",
    "PARK_POS",
    "PART_COLORS",
    "GeomType",
    "ObjectCfg",
    "PartGeometry",
    "PrimitiveGeom",
    "as_quat",
    "as_vec3",
    "build_part_geometry",
    "free_joint_name",
    "geom_name",
    "geom_part_map",
    "make_box",
    "make_chair",
    "make_table",
    "make_whiteboard",
    "object_body_id",
    "object_editor",
    "object_from_dict",
    "object_maker",
    "object_mocap_id",
    "object_qpos_adr",
    "object_to_dict",
    "park_pos",
    "part_geom_ids",
    "part_surface_distance",
    "primitive_sdf",
    "quat_rotate_inverse",
    "register_object",
    "set_object_pose",
]
