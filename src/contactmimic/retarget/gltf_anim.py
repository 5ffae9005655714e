"""glTF animation sampling (channels -> local -> global transforms at a fixed rate) and
frame-rate resampling of sampled tracks (positions linear, quaternions slerp)."""

from __future__ import annotations

import numpy as np

from contactmimic.errors import ClipFormatError
from contactmimic.retarget.gltf_math import slerp, trs_matrix
from contactmimic.retarget.gltf_types import Animation, Channel, Gltf, _compose


# ---------------------------------------------------------------------------------------------
# Animation sampling
# ---------------------------------------------------------------------------------------------
def get_animation(gltf: Gltf, animation: int | str | None = None) -> Animation:
    """One animation by index or name; ``None`` merges: animation 0 plus every later one that
    animates only nodes not animated yet (exporters often write one animation per object:
    skeleton, chair, ...; a later take of the same nodes is skipped)."""
    if not gltf.animations:
        raise ClipFormatError(
            f"file {gltf.path.name} has no animation; pass a HUMOTO sequence (animated) .glb"
        )
    if animation is None:
        if len(gltf.animations) == 1:
            return gltf.animations[0]
        channels: list[Channel] = []
        names: list[str] = []
        taken: set[int] = set()
        for a in gltf.animations:
            nodes = {c.node for c in a.channels}
            if nodes and not nodes & taken:
                channels += a.channels
                names.append(a.name)
                taken |= nodes
        return Animation("+".join(names), channels)
    if isinstance(animation, str):
        for a in gltf.animations:
            if a.name == animation:
                return a
        raise ClipFormatError(
            f"file {gltf.path.name} has no animation {animation!r}; it has "
            f"{[a.name for a in gltf.animations]}"
        )
    if not 0 <= animation < len(gltf.animations):
        raise ClipFormatError(
            f"file {gltf.path.name}: animation {animation} out of range "
            f"(it has {len(gltf.animations)})"
        )
    return gltf.animations[animation]


def sample_times(gltf: Gltf, fps: float = 30.0, animation: int | str | None = None) -> np.ndarray:
    """Sample times ``start + k / fps`` covering the animation (last one <= its end)."""
    if fps <= 0:
        raise ClipFormatError(f"fps {fps} must be > 0")
    anim = get_animation(gltf, animation)
    start, end = anim.start, anim.end
    n = int(np.floor((end - start) * fps + 1e-6)) + 1
    return start + np.arange(n) / fps


def _eval_channel(ch: Channel, t: np.ndarray) -> np.ndarray:
    times, values = ch.times, ch.values
    if len(times) == 1:
        return np.repeat(values[:1], len(t), axis=0)
    if ch.interpolation == "STEP":
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        return values[i]
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    dt = times[i + 1] - times[i]
    alpha = np.clip((t - times[i]) / np.where(dt > 0, dt, 1.0), 0.0, 1.0)
    alpha = np.where(dt > 0, alpha, 1.0)
    if ch.path == "rotation":
        return slerp(values[i], values[i + 1], alpha)
    return values[i] + alpha[:, None] * (values[i + 1] - values[i])


def sample_local(gltf: Gltf, times: np.ndarray, animation: int | str | None = None) -> np.ndarray:
    """(num_nodes, T, 4, 4) local transforms at ``times`` (unanimated nodes stay at rest)."""
    anim = get_animation(gltf, animation)
    T = len(times)
    trs = {
        "translation": np.stack([np.broadcast_to(n.translation, (T, 3)) for n in gltf.nodes]),
        "rotation": np.stack([np.broadcast_to(n.rotation, (T, 4)) for n in gltf.nodes]),
        "scale": np.stack([np.broadcast_to(n.scale, (T, 3)) for n in gltf.nodes]),
    }
    for part in trs.values():
        part.setflags(write=True)
    for ch in anim.channels:
        trs[ch.path][ch.node] = _eval_channel(ch, np.asarray(times, float))
    return trs_matrix(trs["translation"], trs["rotation"], trs["scale"])


def sample_animation(
    gltf: Gltf, fps: float = 30.0, animation: int | str | None = None
) -> dict[str, np.ndarray]:
    """Global (T, 4, 4) transforms (file axes and units) of every node at ``fps``.

    Translation and scale are interpolated linearly, rotations (glTF xyzw quaternions) by
    shortest-path slerp, STEP samplers hold their key; then global = parent_global @ local.
    Keys are ``gltf.node_names``; times are :func:`sample_times`.
    """
    times = sample_times(gltf, fps, animation)
    g = _compose(gltf, sample_local(gltf, times, animation))
    return {name: g[i] for i, name in enumerate(gltf.node_names)}


# ---------------------------------------------------------------------------------------------
# Resampling
# ---------------------------------------------------------------------------------------------
def resample_count(num_frames: int, fps_in: float, fps_out: float) -> int:
    """Frames at ``fps_out`` that fit in the span of ``num_frames`` frames at ``fps_in``."""
    return int(np.floor((num_frames - 1) / fps_in * fps_out + 1e-6)) + 1


def _resample_index(
    num_frames: int, fps_in: float, fps_out: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(resample_count(num_frames, fps_in, fps_out)) / fps_out * fps_in
    i = np.clip(np.floor(t + 1e-9).astype(np.int64), 0, max(num_frames - 2, 0))
    alpha = np.clip(t - i, 0.0, 1.0) if num_frames > 1 else np.zeros_like(t)
    return i, np.minimum(i + 1, num_frames - 1), alpha


def resample_linear(values: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Linear interpolation along axis 0 from ``fps_in`` to ``fps_out`` (same start time)."""
    values = np.asarray(values, float)
    i, j, alpha = _resample_index(len(values), fps_in, fps_out)
    a = alpha.reshape(-1, *([1] * (values.ndim - 1)))
    return values[i] + a * (values[j] - values[i])


def resample_poses(poses: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """(T, 7) position + quaternion wxyz: positions linear, quaternions slerp."""
    poses = np.asarray(poses, float)
    i, j, alpha = _resample_index(len(poses), fps_in, fps_out)
    pos = resample_linear(poses[:, :3], fps_in, fps_out)
    quat = slerp(poses[i, 3:], poses[j, 3:], alpha)
    for t in range(1, len(quat)):
        if np.dot(quat[t], quat[t - 1]) < 0:
            quat[t] = -quat[t]
    return np.concatenate((pos, quat), axis=1)
