"""Run a policy on the paper's four trajectory sets and record what the metrics need."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from contactmimic.envs.episode_start import start_episodes
from contactmimic.eval.metrics import Rollout
from contactmimic.managers.command_protocols import ContactReference, ReferenceCommand

if TYPE_CHECKING:
    from tensordict import TensorDict
    from tqdm import tqdm

    from contactmimic.envs.rl_env import ManagerBasedRLEnv

SETS: dict[str, tuple[bool, bool]] = {
    "near_on": (False, False), "far_off": (True, False),
    "near_off": (False, True), "far_on": (True, True),
}
"""Set -> (far keypoints, flip): near keypoints carry the label on, far ones off, and the
flip swaps it (the contact command, ``ContactReference``)."""


def seed_of_set(seed: int, name: str) -> int:
    """The seed of a set's episodes: one stream per (evaluation seed, the set's index in
    ``SETS``), so that two sets that run the same keypoints and label (Sit-And-Squat's far
    sets, ``set_spec``) are still different episodes, and every set's episodes are the same
    whichever sets run before it."""
    state = np.random.SeedSequence((seed, list(SETS).index(name))).generate_state(1)
    return int(state[0])


def reseed_episodes(env: ManagerBasedRLEnv, seed: int) -> None:
    """Seed torch's generators with ``seed`` and draw every world's start-up randomisation
    (masses, frictions, the centre-of-mass and calibration offsets: the env's ``startup``
    events) again: what makes one episode of a trajectory set differ from another (the
    start is the reference's frame 0, without noise)."""
    torch.manual_seed(seed)
    env.event_manager.apply("startup")


def set_spec(cmd: ContactReference, name: str) -> dict[str, bool]:
    """The command settings of a set. Without a far clip (Sit-And-Squat, whose no-contact
    version is the chair removed rather than an inflated one) the far sets follow the near
    keypoints with the object kept, as the paper evaluates them: far_off with the task
    label off, far_on with it forced on."""
    far, flip = SETS[name]
    if far and cmd.num_clips < 2:
        return {"far": False, "flip": not flip}
    return {"far": far, "flip": flip}


def start_set(env: ManagerBasedRLEnv, name: str) -> Any:
    """Every world at frame 0 of the set's trajectory; returns the first observations."""
    return start_sets(env, (name,))


def set_worlds(num_envs: int, names: Sequence[str]) -> dict[str, slice]:
    """The worlds of each set when ``names`` share an env: equal consecutive blocks."""
    if num_envs % len(names):
        raise ValueError(f"{num_envs} worlds do not split into {len(names)} equal sets")
    per_set = num_envs // len(names)
    return {name: slice(i * per_set, (i + 1) * per_set) for i, name in enumerate(names)}


def start_sets(env: ManagerBasedRLEnv, names: Sequence[str]) -> Any:
    """Each set's block of worlds (``set_worlds``) at frame 0 of its trajectory; returns
    the first observations."""
    cmd = env.command_manager.find(ContactReference)
    blocks = set_worlds(env.num_envs, names)

    def place(worlds: torch.Tensor) -> None:
        for name, block in blocks.items():
            spec = set_spec(cmd, name)
            mask = torch.zeros_like(worlds)
            mask[block] = True
            cmd.start_episode(worlds & mask, 0, far=spec["far"], flip=spec["flip"])

    return start_episodes(env, place)


def set_steps(cmd: ReferenceCommand, max_steps: int | None = None) -> int:
    """Control steps of one trajectory set: the whole clip, or ``max_steps`` of it."""
    return cmd.num_frames - 1 if max_steps is None else min(max_steps, cmd.num_frames - 1)


def run_set(env: ManagerBasedRLEnv, policy: Callable[[TensorDict], torch.Tensor], name: str,
            key_joint: str, max_steps: int | None = None,
            on_step: Callable[[Any, Any, torch.Tensor], None] | None = None,
            progress: tqdm | None = None, stop_when_all_ended: bool = True,
            seed: int | None = None) -> Rollout:
    """One episode per world over the whole clip (frame 0 to the end). ``progress``: a
    ``tqdm`` bar told of each step and, now and then, of the episodes ended early.
    ``seed``: the worlds' randomisation drawn again from it first (``reseed_episodes``;
    cm-eval passes ``seed_of_set``), else the worlds keep the randomisation they have.

    Once every episode has ended the set stops (``stop_when_all_ended``): the steps after
    count for no episode (every metric reads the steps where ``alive``), so the rollout is
    shorter and the metrics are the same."""
    cmd = env.command_manager.find(ContactReference)
    if seed is not None:
        reseed_episodes(env, seed)
    obs = start_set(env, name)
    return _record(env, policy, obs, set_steps(cmd, max_steps), key_joint, on_step, progress,
                   stop_when_ended=stop_when_all_ended)


def run_sets(env: ManagerBasedRLEnv, policy: Callable[[Any], torch.Tensor],
             names: Sequence[str], key_joint: str,
             max_steps: int | None = None) -> dict[str, Rollout]:
    """Several sets in one rollout of the env, each on its block of worlds
    (``set_worlds``): one episode per world, as ``run_set``. The rollout ends early once
    every episode has ended (one host read per step); the metrics are
    those of the whole clip, which count no step after an episode's end."""
    rollout = record_episodes(env, policy, start_sets(env, names), key_joint, max_steps)
    return {name: episodes_of(rollout, block)
            for name, block in set_worlds(env.num_envs, names).items()}


def record_episodes(env: ManagerBasedRLEnv, policy: Callable[[Any], torch.Tensor],
                    obs: TensorDict, key_joint: str, max_steps: int | None = None) -> Rollout:
    """One episode per world from the state ``obs`` observes (worlds an
    ``envs.episode_start.start_episodes`` placement put at frame 0) over the whole clip, or
    ``max_steps`` of it, ending once every episode has ended; each step records the
    episode's own state (``_LastState``)."""
    cmd = env.command_manager.find(ContactReference)
    return _record(env, policy, obs, set_steps(cmd, max_steps), key_joint, None, None,
                   stop_when_ended=True)


def episodes_of(r: Rollout, worlds: slice) -> Rollout:
    """The part of a rollout recorded in ``worlds``."""
    return dataclasses.replace(
        r, alive=r.alive[:, worlds], failed=r.failed[worlds], force=r.force[:, worlds],
        body_pos=r.body_pos[:, worlds], ref_body_pos=r.ref_body_pos[:, worlds],
        key_torque=r.key_torque[:, worlds],
        object_pos=None if r.object_pos is None else r.object_pos[:, worlds])


class _LastState:
    """What a rollout records of each step, read by the env's before-reset hook
    (``ManagerBasedRLEnv.add_before_reset_hook``): the state the step's rewards scored,
    which for an episode that ends in the step is its own last state, not the first of the
    episode the env's auto-reset starts in its world. Written into buffers allocated here
    (on CUDA the hook is part of the captured step graph); ``take`` copies them out."""

    def __init__(self, env: ManagerBasedRLEnv, cmd: ContactReference, key_joint: int) -> None:
        self.env, self.cmd, self.key_joint = env, cmd, key_joint
        self.free = env.scene.free_objects  # object displacement: every object contact moves
        self.values = {k: v.clone() for k, v in self._read().items()}

    def _read(self) -> dict[str, torch.Tensor]:
        cmd, env = self.cmd, self.env
        out = {"force": cmd.contacts.force(), "body": cmd.robot_body_pos_w,
               # the reference frame the step's rewards score (the commands advance after)
               "ref": cmd.reference_around_robot(cmd.frame)[0],
               "tau": env.robot.applied_torque[:, self.key_joint]}
        if self.free:
            out["obj"] = torch.stack([o.pos_w for o in self.free], dim=1)  # (N, K, 3)
        return out

    def __call__(self, dones: torch.Tensor) -> None:
        for k, v in self._read().items():
            self.values[k].copy_(v)

    def take(self) -> dict[str, torch.Tensor]:
        return {k: v.clone() for k, v in self.values.items()}


def _record(env: ManagerBasedRLEnv, policy: Callable[[TensorDict], torch.Tensor],
            obs: TensorDict,
            steps: int, key_joint: str,
            on_step: Callable[[Any, Any, torch.Tensor], None] | None,
            progress: tqdm | None, stop_when_ended: bool) -> Rollout:
    """``steps`` policy steps from ``obs``, recorded on the device and read back once at
    the end (no host sync per step unless ``progress`` shows counts); ``stop_when_ended``:
    fewer once every episode has ended (one host read per step). Each step records the
    state before the env's auto-reset (``_LastState``)."""
    cmd = env.command_manager.find(ContactReference)
    pelvis = list(cmd.clip_body_names).index(env.cfg.robot.root_body)
    parts = tuple(cmd.part_names.index(p) for p in cmd.clip.metadata["target_parts"])
    alive = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)
    failed = torch.zeros_like(alive)
    last = _LastState(env, cmd, env.robot.joint_names.index(key_joint))
    rec: dict[str, list[torch.Tensor]] = {k: [] for k in ("alive", *last.values)}
    remove_hook = env.add_before_reset_hook(last)
    try:
        with torch.inference_mode():
            for _ in range(steps):
                actions = policy(obs)
                if on_step is not None:
                    on_step(env, obs, alive)
                obs, _, dones, extras = env.step(actions)
                rec["alive"].append(alive.clone())
                for k, v in last.take().items():
                    rec[k].append(v)
                failed |= alive & dones & ~extras["time_outs"]
                alive &= ~dones
                if progress is not None:
                    progress.update(1)
                    if progress.n % 25 == 0 and not progress.disable:
                        progress.set_postfix(ended=int((~alive).sum()),
                                             failed=int(failed.sum()))
                if stop_when_ended and not bool(alive.any()):
                    if progress is not None:
                        progress.update(steps - len(rec["alive"]))
                        progress.set_postfix(ended=env.num_envs, failed=int(failed.sum()))
                    break
    finally:
        remove_hook()

    def stack(k: str) -> np.ndarray:
        return torch.stack(rec[k]).cpu().numpy()

    free = "obj" in rec
    return Rollout(dt=env.step_dt, alive=stack("alive"), failed=failed.cpu().numpy(),
                   force=stack("force"), target_parts=parts, body_pos=stack("body"),
                   ref_body_pos=stack("ref"), pelvis_index=pelvis, key_torque=stack("tau"),
                   object_pos=stack("obj") if free else None)
