"""The ContactMimic recipe for the G1: the tracking recipe plus the objects, the contact
command and its augmentations, contact observations and the contact-aware rewards (paper
3.1-3.2, appendix B; weights and parameters from the paper's tables), one function per
manager's additions."""

from __future__ import annotations

from collections.abc import Sequence

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.errors import ClipFormatError
from contactmimic.managers.term_cfg import (
    EventMode,
    EventTermCfg,
    ObservationTermCfg,
    RewardTermCfg,
    UniformNoiseCfg,
)
from contactmimic.mdp import events, observations
from contactmimic.motion.clip import load_clip_metadata, resolve_clip_path
from contactmimic.objects.parts import ObjectCfg
from contactmimic.objects.serialize import scene_objects_from_metadata
from contactmimic.tasks.contact.mdp import contact_terms
from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommandCfg
from contactmimic.tasks.contact.motion_settings import MotionSettings, Variant
from contactmimic.tasks.tracking.config.g1.env_cfg import (
    CMD,
    FLOOR_SENSOR,
    critic_terms,
    make_tracking_env_cfg,
    paper_actor_terms,
)
from contactmimic.tasks.tracking.mdp.motion_command import MotionCommandCfg
from contactmimic.tasks.tracking.mdp.onboard_observations import (
    OnboardAnchorOri,
    OnboardKeypoints,
)


def clip_objects(m: MotionSettings) -> tuple[tuple[ObjectCfg, ...], ObjectCfg]:
    """The objects the motion's clip describes and the one it moves (its first without a
    name in the metadata). Only the object description is read: the env loads the clip
    itself, once (the command)."""
    meta = load_clip_metadata(resolve_clip_path(m.clip))
    objects = scene_objects_from_metadata(meta)
    if not objects:
        raise ClipFormatError(
            f"clip {m.clip} describes no object; contact tasks need a clip from "
            "tools/make_clips.py")
    moving_name = (meta.get("object") or {}).get("name")
    return objects, next((o for o in objects if o.name == moving_name), objects[0])


def contact_command(
    motion: MotionCommandCfg, m: MotionSettings, variant: Variant
) -> ContactMotionCommandCfg:
    """The tracking recipe's motion command with the contact command and its augmentations
    (off unless ``variant`` is ``full``)."""
    aug = variant in ("full", "onboard")
    return ContactMotionCommandCfg.of(
        motion,
        far_clip_path=m.far_clip,
        p_remove=m.p_remove if aug else 0.0,
        p_flip=m.p_flip if aug else 0.0,
        p_far=m.p_far if aug else 0.0,
        stand_ratio=m.stand_ratio,
    )


def contact_events(objects: Sequence[ObjectCfg],
                   mode: EventMode = "reset") -> dict[str, EventTermCfg]:
    """Randomisation beyond the tracking recipe's, drawn again at each episode start as the
    paper says (appendix: "at each episode start, robot link masses, joint friction, and
    object friction and mass"): link masses, joint friction, the objects' friction and the
    free objects' masses. ``mode="startup"`` draws them once per world instead."""
    out = {
        "link_masses": EventTermCfg(
            events.randomize_body_mass,
            {"body_names": None, "scale_range": (0.9, 1.1)},
            mode=mode,
        ),
        "joint_friction": EventTermCfg(
            events.randomize_joint_friction, {"range": (0.0, 0.3)}, mode=mode
        ),
        "object_friction": EventTermCfg(
            events.randomize_geom_friction,
            {
                "geom_names": [
                    f"{obj.name}/{p}/{i}"
                    for obj in objects for p, g in obj.parts.items() for i in range(len(g))
                ],
                "static_range": (0.4, 1.2),
            },
            mode=mode,
        ),
    }
    free = [obj.name for obj in objects if not obj.fixed]
    if free:
        out["object_mass"] = EventTermCfg(
            events.randomize_body_mass,
            {"body_names": free, "scale_range": (0.7, 1.3)},
            mode=mode,
        )
    return out


def contact_actor_terms() -> dict[str, ObservationTermCfg]:
    """The paper's actor observation with the (noisy) contact command."""
    actor = paper_actor_terms()
    actor["contact_command"] = ObservationTermCfg(
        contact_terms.contact_command, CMD, noise=UniformNoiseCfg(-0.1, 0.1)
    )
    return actor


def onboard_actor_terms() -> dict[str, ObservationTermCfg]:
    """The contact actor without what the G1 does not measure (``-Onboard``): the reference
    anchor's orientation and the keypoints read the anchor's orientation only (IMU and
    encoders, heading relative to the episode start), never its world position; no base
    linear velocity. Same noise as the paper actor's terms they replace."""
    def noise(x: float) -> UniformNoiseCfg:
        return UniformNoiseCfg(-x, x)

    return {
        "command": ObservationTermCfg(observations.generated_commands, CMD),
        "anchor_ori_start_b": ObservationTermCfg(OnboardAnchorOri, CMD, noise=noise(0.05)),
        "joint_pos": ObservationTermCfg(observations.joint_pos_rel, noise=noise(0.01)),
        "joint_vel": ObservationTermCfg(observations.joint_vel, noise=noise(0.5)),
        "base_ang_vel": ObservationTermCfg(observations.base_ang_vel, noise=noise(0.2)),
        "projected_gravity": ObservationTermCfg(observations.projected_gravity,
                                                noise=noise(0.05)),
        "keypoints_anchor_b": ObservationTermCfg(OnboardKeypoints, CMD, noise=noise(0.05)),
        "actions": ObservationTermCfg(observations.last_action),
        "contact_command": ObservationTermCfg(
            contact_terms.contact_command, CMD, noise=noise(0.1)),
    }


def contact_critic_terms(moving: ObjectCfg) -> dict[str, ObservationTermCfg]:
    """The tracking critic with the contact command, the actual contacts, the episode kind
    and (for a free ``moving`` object) the object's pose."""
    critic = critic_terms()
    critic["contact_command"] = ObservationTermCfg(contact_terms.contact_command, CMD)
    critic["actual_contact"] = ObservationTermCfg(contact_terms.actual_contact_state)
    critic["episode_kind"] = ObservationTermCfg(contact_terms.episode_kind, CMD)
    if not moving.fixed:  # the state of the object the clip moves
        critic["object_pose_b"] = ObservationTermCfg(contact_terms.object_pose_b, CMD)
    return critic


def contact_rewards(m: MotionSettings) -> dict[str, RewardTermCfg]:
    """The contact rewards (label match in the motion's mode, distance) and the floor-contact
    penalty that spares the commanded contacts (it replaces the tracking recipe's)."""
    return {
        "contact_label_match": RewardTermCfg(
            contact_terms.contact_label_match,
            {**CMD, "mode": m.mode, "fp_weight": 1.0, "over": "body"},
            weight=4.0,
        ),
        "contact_distance": RewardTermCfg(
            contact_terms.contact_distance, {**CMD, "sigma": 0.2, "delta": 0.05}, weight=3.0
        ),
        "undesired_contacts": RewardTermCfg(
            contact_terms.undesired_contacts_unless_commanded,
            {**CMD, "sensor": FLOOR_SENSOR},
            weight=-0.1,
        ),
    }


def make_contact_env_cfg(m: MotionSettings, variant: Variant = "full") -> EnvCfg:
    """``full``: ContactMimic; ``keypoint_only``: the BeyondMimic baseline (no contact obs
    or rewards, contact clip only); ``no_aug``: contact obs and rewards, no augmentation;
    ``onboard``: ContactMimic whose actor reads only what the G1 measures (the critic keeps
    its privileged inputs)."""
    objects, moving = clip_objects(m)
    cfg = make_tracking_env_cfg(
        m.clip,
        episode_length_s=15.0,
        actor="beyondmimic" if variant == "keypoint_only" else "paper",
        joint_reset_range=0.35,
    )
    cfg.scene.objects = {obj.name: obj for obj in objects}
    motion = cfg.commands["motion"]
    assert isinstance(motion, MotionCommandCfg)  # the tracking recipe's
    cfg.commands["motion"] = contact_command(motion, m, variant)
    cfg.events.update(contact_events(objects))
    if variant == "keypoint_only":
        return cfg
    cfg.observations["actor"].terms = (
        onboard_actor_terms() if variant == "onboard" else contact_actor_terms())
    cfg.observations["critic"].terms = contact_critic_terms(moving)
    cfg.rewards.update(contact_rewards(m))
    return cfg
