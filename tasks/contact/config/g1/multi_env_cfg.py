"""The ContactMimic recipe over a set of motions (one policy, several motions): the recipe
of the first motion (observations, rewards, events, PPO), with the scene of every motion's
objects (``mdp/motion_set.py``) and the multi-motion command (``mdp/multi_motion_command.py``).

What the policy sees does not grow with the number of motions: the actor gets what a
single-motion policy gets (the reference of its world's motion and that motion's contact
command, one entry per contact body); ``motion_one_hot=True`` adds the motion id as a
one-hot to the actor and the critic. The label reward's mode is the first motion's."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from contactmimic.envs.env_cfg import EnvCfg
from contactmimic.errors import ContactMimicError
from contactmimic.managers.term_cfg import ObservationTermCfg
from contactmimic.motion.clip import load_clip_metadata, resolve_clip_path
from contactmimic.objects.serialize import scene_objects_from_metadata
from contactmimic.robots.g1 import robot_cfg
from contactmimic.tasks.contact.config.g1.env_cfg import contact_events, make_contact_env_cfg
from contactmimic.tasks.contact.mdp import contact_terms, multi_motion_terms
from contactmimic.tasks.contact.mdp.contact_command import ContactMotionCommandCfg
from contactmimic.tasks.contact.mdp.motion_set import layout_motion_set
from contactmimic.tasks.contact.mdp.multi_motion_cfg import MotionEntry, MotionSampling
from contactmimic.tasks.contact.mdp.multi_motion_command import MultiMotionCommandCfg
from contactmimic.tasks.contact.motion_settings import MotionSettings, Variant, motion_name
from contactmimic.tasks.tracking.config.g1.env_cfg import CMD


def _far_paths(m: MotionSettings) -> tuple[str, ...]:
    if m.far_clip is None:
        return ()
    return (m.far_clip,) if isinstance(m.far_clip, str) else tuple(m.far_clip)


def make_multi_contact_env_cfg(
    motions: Sequence[MotionSettings],
    variant: Variant = "full",
    mix_contact_groups: Sequence[str] = (),
    mix_contact_prob: float = 0.0,
    motion_sampling: MotionSampling = "uniform",
    motion_one_hot: bool = False,
) -> EnvCfg:
    """The env config of one policy over ``motions`` (their augmentation probabilities:
    the first motion's)."""
    if not motions:
        raise ContactMimicError("a motion set needs at least one motion")
    names = [m.name for m in motions]
    if len(set(names)) != len(names):
        raise ContactMimicError(f"motions {names}: give each motion once (names must differ)")
    objects = [scene_objects_from_metadata(load_clip_metadata(resolve_clip_path(m.clip)))
               for m in motions]
    layout = layout_motion_set(objects, names)
    cfg = make_contact_env_cfg(motions[0], variant)
    cfg.scene.objects = {obj.name: obj for obj in layout.entities}
    cfg.events.pop("object_mass", None)  # the first motion's: the set's objects instead
    cfg.events.update(contact_events(layout.entities))
    contact = cfg.commands["motion"]
    assert isinstance(contact, ContactMotionCommandCfg)  # make_contact_env_cfg's
    fields = {f.name: getattr(contact, f.name) for f in dataclasses.fields(contact)
              if f.name != "class_type"}
    cfg.commands["motion"] = MultiMotionCommandCfg(
        **fields,
        motions=tuple(MotionEntry(name=m.name, clip_path=str(resolve_clip_path(m.clip)),
                                  far_clip_paths=tuple(str(resolve_clip_path(p))
                                                       for p in _far_paths(m)))
                      for m in motions),
        motion_sampling=motion_sampling,
        mix_contact_groups=tuple(mix_contact_groups),
        mix_contact_prob=mix_contact_prob,
    )
    if variant == "keypoint_only":
        return cfg
    critic = cfg.observations["critic"].terms
    critic["episode_kind"] = ObservationTermCfg(multi_motion_terms.episode_kind, CMD)
    if any(not o.fixed for o in layout.entities):  # the state of the moved object
        critic["object_pose_b"] = ObservationTermCfg(contact_terms.object_pose_b, CMD)
    if motion_one_hot:
        for group in ("actor", "critic"):
            cfg.observations[group].terms["motion_id"] = ObservationTermCfg(
                multi_motion_terms.motion_one_hot, CMD)
    return cfg


def clip_motions(clips: Sequence[str]) -> list[MotionSettings]:
    """The motions of ``--clips``: each labelled clip with its object and far variants
    (``clip_command.check_contact_clip``), named by its metadata (or file stem)."""
    from contactmimic.tasks.contact.config.g1.key_joints import key_joint_for
    from contactmimic.tasks.contact.mdp.clip_command import check_contact_clip, far_clip_for

    joint_names = robot_cfg().joint_names
    motions: list[MotionSettings] = []
    for clip in clips:
        data = check_contact_clip(clip, joint_names)
        path = resolve_clip_path(clip)
        name = motion_name(data.metadata.get("name"), path, [m.name for m in motions])
        motions.append(MotionSettings(
            name=name, clip=str(path), far_clip=far_clip_for(data, path),
            mode=data.metadata.get("mode", "balanced"),
            key_joint=key_joint_for(list(data.metadata["target_bodies"]))))
    return motions


def make_contact_multi_env_cfg(clips: Sequence[str] | None = None,
                               mix_contact_groups: Sequence[str] | None = None,
                               mix_contact_prob: float | None = None,
                               variant: Variant = "full") -> EnvCfg:
    """The env config of ``Contact-Multi --clips A.npz B.npz ...``."""
    if not clips or len(clips) < 2:
        raise ContactMimicError(
            "Contact-Multi needs --clips A.npz B.npz ... (two or more labelled clips with "
            "their objects; one clip: use --task Contact-Clip --clip)")
    return make_multi_contact_env_cfg(
        clip_motions(clips), variant, mix_contact_groups=tuple(mix_contact_groups or ()),
        mix_contact_prob=0.3 if mix_contact_groups and mix_contact_prob is None
        else float(mix_contact_prob or 0.0))
