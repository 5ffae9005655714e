"""The clips of a motion set packed along time (no padding): per clip its offset and
length, per motion its near clip, far variants, label columns, task pairs, objects and
sampling bins (``mdp/multi_motion_command.py`` reads them as device tensors)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from contactmimic.errors import ClipFormatError
from contactmimic.motion.clip import MotionClip
from contactmimic.motion.far_variants import EVAL_INFLATION_M
from contactmimic.objects.serialize import scene_objects_from_metadata
from contactmimic.tasks.contact.mdp.motion_set import MotionSetLayout, layout_motion_set

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv
    from contactmimic.tasks.contact.mdp.multi_motion_cfg import MotionEntry


def motion_set_layout(clips: Sequence[MotionClip], names: Sequence[str]) -> MotionSetLayout:
    """The scene layout of the motions whose near clips are ``clips``."""
    return layout_motion_set([scene_objects_from_metadata(c.metadata) for c in clips], names)


def check_same_format(clips: Sequence[MotionClip], paths: Sequence[str]) -> None:
    """One error line when the clips of a set are not of one robot and frame rate."""
    first = clips[0]
    for clip, path in zip(clips[1:], paths[1:], strict=True):
        if clip.fps != first.fps:
            raise ClipFormatError(f"clip {path} has {clip.fps:g} fps but {paths[0]} has "
                                  f"{first.fps:g}; resample the clips to one rate")
        if tuple(clip.joint_names) != tuple(first.joint_names):
            raise ClipFormatError(f"clip {path} is of another robot than {paths[0]} (joint "
                                  "names differ); give clips of one robot")
        if tuple(clip.contact_body_names) != tuple(first.contact_body_names):
            raise ClipFormatError(f"clip {path} labels other contact bodies than {paths[0]}; "
                                  "regenerate the clips for one robot (tools/make_clips.py)")


def _eval_far(inflations: Sequence[float]) -> int:
    for k, d in enumerate(inflations):
        if abs(d - EVAL_INFLATION_M) < 1e-6:
            return k
    return len(inflations) // 2


@dataclass
class PackedMotions:
    names: tuple[str, ...]
    clips: list[MotionClip]
    paths: list[str]
    offsets: list[int]
    """Per clip: its first row in the packed arrays."""
    lengths: list[int]
    """Per motion: frames of its clips."""
    near_clip: list[int]
    eval_far_clip: list[int]
    far_inflations_m: list[tuple[float, ...]]
    part_names: list[tuple[str, ...]]
    """Per motion: its label columns (padded with ``pad<i>`` to ``num_slots``)."""
    num_slots: int
    num_bins: list[int]
    max_bins: int
    moving_entity: list[int]
    layout: MotionSetLayout
    arrays: dict[str, np.ndarray]

    def tensors(self, dev: torch.device | str) -> dict[str, torch.Tensor]:
        return {k: torch.as_tensor(v, device=dev) for k, v in self.arrays.items()}


ClipLoader = Callable[[str, "ManagerBasedRLEnv"], MotionClip]
"""Reads a clip path for an env (the command's ``_load``)."""


@dataclass
class _LoadedClips:
    clips: list[MotionClip]  # per motion its near clip, then its far variants
    paths: list[str]
    near_clip: list[int]  # per motion: the index of its near clip
    fars: list[tuple[float, ...]]  # per motion: the inflations of its far clips


def _load_clips(motions: Sequence[MotionEntry], load: ClipLoader,
                env: ManagerBasedRLEnv) -> _LoadedClips:
    out = _LoadedClips([], [], [], [])
    for m in motions:
        near = load(m.clip_path, env)
        if near.contact_labels is None:
            raise ClipFormatError(f"clip {m.clip_path} (motion {m.name}) has no contact labels; "
                                  "a motion set needs labelled clips (tools/make_clips.py)")
        out.near_clip.append(len(out.clips))
        out.clips.append(near)
        out.paths.append(m.clip_path)
        infl = []
        for p in m.far_clip_paths:
            far = load(p, env)
            if far.num_frames != near.num_frames or far.contact_labels is None:
                raise ClipFormatError(f"far clip {p} has {far.num_frames} frames, "
                                      f"{m.clip_path} {near.num_frames}; or it has no labels: "
                                      "write both with tools/make_clips.py")
            out.clips.append(far)
            out.paths.append(p)
            infl.append(float(far.metadata.get("inflation_m", 0.0)))
        out.fars.append(tuple(infl))
    check_same_format(out.clips, out.paths)
    return out


def _reference_arrays(clips: list[MotionClip], body_names: list[str], anchor: str,
                      robot_root: str, num_slots: int) -> dict[str, np.ndarray]:
    """The reference of every frame of every clip: joints, tracked bodies, anchor, root and
    contact labels (padded to ``num_slots`` columns)."""

    def stack(get: Callable[[MotionClip], np.ndarray]) -> np.ndarray:
        return np.concatenate([get(c) for c in clips]).astype(np.float32)

    def body(c: MotionClip, names_: list[str]) -> np.ndarray:
        return c.body_indices(names_)

    arrays: dict[str, np.ndarray] = {
        "ref_joint_pos": stack(lambda c: c.joint_pos),
        "ref_joint_vel": stack(lambda c: c.joint_vel),
        "ref_body_pos": stack(lambda c: c.body_pos_w[:, body(c, body_names)]),
        "ref_body_quat": stack(lambda c: c.body_quat_w[:, body(c, body_names)]),
        "ref_body_lin_vel": stack(lambda c: c.body_lin_vel_w[:, body(c, body_names)]),
        "ref_body_ang_vel": stack(lambda c: c.body_ang_vel_w[:, body(c, body_names)]),
    }
    for key, body_name in (("anchor_pos_all", anchor), ("anchor_quat_all", anchor),
                           ("root_pos", robot_root), ("root_quat", robot_root),
                           ("root_lin_vel", robot_root), ("root_ang_vel", robot_root)):
        field = {"pos": "body_pos_w", "quat": "body_quat_w", "lin": "body_lin_vel_w",
                 "ang": "body_ang_vel_w"}[key.split("_")[1]]

        def one_body(c: MotionClip, f: str = field, n: str = body_name) -> np.ndarray:
            return np.asarray(getattr(c, f))[:, body(c, [n])[0]]

        arrays[f"ref_{key}"] = stack(one_body)

    def padded(labels: np.ndarray) -> np.ndarray:
        out = np.zeros((*labels.shape[:2], num_slots), dtype=np.float32)
        out[..., : labels.shape[2]] = labels
        return out

    arrays["ref_labels"] = np.concatenate([padded(np.asarray(c.contact_labels)) for c in clips])
    return arrays


def _object_tracks(loaded: _LoadedClips, nears: list[MotionClip], layout: MotionSetLayout,
                   num_motions: int) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Per motion the scene entity its clips move and the static poses of every entity,
    and the packed object track of every clip (a far clip without one: the near track's
    first pose, held)."""
    moving, static = [], np.zeros((num_motions, len(layout.entities), 7), dtype=np.float32)
    static[..., 3] = 1.0
    tracks = []
    for k, near in enumerate(nears):
        objects = scene_objects_from_metadata(near.metadata)
        obj_names = [o.name for o in objects]
        j = obj_names.index(near.object_name) if near.object_name in obj_names else 0
        moving.append(layout.entity_of[k][j])
        for jj, e in enumerate(layout.entity_of[k]):
            static[k, e] = layout.poses[k][jj]
        own = near.object_pose if near.object_pose is not None else np.tile(
            np.asarray(layout.poses[k][j], dtype=np.float32), (near.num_frames, 1))
        tracks.append(own)
        rest = np.tile(own[:1], (near.num_frames, 1))
        first = loaded.near_clip[k] + 1
        for c in loaded.clips[first : first + len(loaded.fars[k])]:
            tracks.append(rest if c.object_pose is None else c.object_pose)
    return moving, static, np.concatenate(tracks).astype(np.float32)


def _clip_arrays(loaded: _LoadedClips, lengths: list[int]) -> dict[str, np.ndarray]:
    """Where each clip sits in the packed arrays, what kind it is, and the motions' lengths."""
    clips, near_clip = loaded.clips, loaded.near_clip
    clip_len = [c.num_frames for c in clips]
    return {
        "clip_offset": np.cumsum([0, *clip_len[:-1]]).astype(np.int64),
        "clip_length": np.asarray(clip_len, dtype=np.int64),
        "clip_is_near": np.asarray([i in near_clip for i in range(len(clips))]),
        "clip_inflation": np.asarray(
            [0.0 if i in near_clip else float(clips[i].metadata.get("inflation_m", 0.0))
             for i in range(len(clips))], dtype=np.float32),
        "near_clips": np.asarray(near_clip, dtype=np.int64),
        "num_far": np.asarray([len(f) for f in loaded.fars], dtype=np.int64),
        "motion_length": np.asarray(lengths, dtype=np.int64),
    }


def _task_masks(motions: Sequence[MotionEntry], nears: list[MotionClip],
                num_slots: int) -> np.ndarray:
    """(motions, bodies, slots): 1 on each motion's task pairs (its entry's, or its clip's)."""
    masks = np.zeros((len(motions), len(nears[0].contact_body_names), num_slots),
                     dtype=np.float32)
    for k, (m, near) in enumerate(zip(motions, nears, strict=True)):
        tb = m.target_bodies or tuple(near.metadata["target_bodies"])
        tp = m.target_parts or tuple(near.metadata["target_parts"])
        for b in tb:
            for p in tp:
                masks[k, near.contact_body_names.index(b), near.object_part_names.index(p)] = 1.0
    return masks


def _bins(lengths: list[int], per_bin: int) -> tuple[list[int], dict[str, np.ndarray]]:
    """Per motion its number of sampling bins, and the bins' arrays."""
    num_bins = [max(1, -(-(t - 1) // per_bin)) for t in lengths]
    max_bins = max(num_bins)
    return num_bins, {
        "num_bins_of": np.asarray(num_bins, dtype=np.int64),
        "frames_per_bin": np.asarray(
            [(t - 1) / b for t, b in zip(lengths, num_bins, strict=True)], dtype=np.float32),
        "bin_valid": (np.arange(max_bins)[None] < np.asarray(num_bins)[:, None]).astype(
            np.float32),
    }


def pack_motions(motions: Sequence[MotionEntry], load: ClipLoader,
                 env: ManagerBasedRLEnv, body_names: list[str], anchor: str,
                 bin_duration_s: float) -> PackedMotions:
    names = tuple(m.name for m in motions)
    loaded = _load_clips(motions, load, env)
    clips, near_clip, fars = loaded.clips, loaded.near_clip, loaded.fars
    nears = [clips[i] for i in near_clip]
    layout = motion_set_layout(nears, names)
    s = layout.num_slots
    arrays = _reference_arrays(clips, body_names, anchor, env.cfg.robot.root_body, s)
    moving, static, arrays["ref_object_pose"] = _object_tracks(loaded, nears, layout,
                                                               len(motions))
    lengths = [c.num_frames for c in nears]
    arrays.update(_clip_arrays(loaded, lengths))
    arrays["task_masks"] = _task_masks(motions, nears, s)
    arrays["motion_columns"] = np.asarray(layout.columns, dtype=np.int64)
    arrays["moving_entities"] = np.asarray(moving, dtype=np.int64)
    arrays["static_poses"] = static
    arrays["entity_active"] = np.asarray([layout.active(k) for k in range(len(motions))])
    num_bins, bin_arrays = _bins(lengths, max(1, round(bin_duration_s * nears[0].fps)))
    arrays.update(bin_arrays)
    part_names = [tuple(n.object_part_names) + tuple(
        f"pad{i}" for i in range(s - len(n.object_part_names))) for n in nears]
    return PackedMotions(
        names=names, clips=clips, paths=loaded.paths,
        offsets=[int(o) for o in arrays["clip_offset"]],
        lengths=lengths, near_clip=near_clip,
        eval_far_clip=[near_clip[k] + 1 + _eval_far(f) if f else near_clip[k]
                       for k, f in enumerate(fars)],
        far_inflations_m=fars, part_names=part_names, num_slots=s, num_bins=num_bins,
        max_bins=max(num_bins), moving_entity=moving, layout=layout, arrays=arrays)
