"""Run a policy on the paper's four trajectory sets and record what the metrics need."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from contactmimic.envs.episode_start import start_episodes
from contactmimic.eval.metrics import Rollout
from contactmimic.mdp.contact_command import ContactMotionCommand

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv

SETS: dict[str, tuple[bool, bool]] = {
    "near_on": (False, False), "far_off": (True, False),
    "near_off": (False, True), "far_on": (True, True),
}
"""Set -> (far keypoints, flip): near keypoints carry the label on, far ones off, and the
flip swaps it (ContactMotionCommand)."""


def set_spec(cmd: Any, name: str) -> dict[str, bool]:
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
    cmd = env.command_manager.term_of("motion", ContactMotionCommand)
    spec = set_spec(cmd, name)

    def place(worlds: torch.Tensor) -> None:
        cmd.start_episode(worlds, 0, far=spec["far"], flip=spec["flip"])

    return start_episodes(env, place)


def set_steps(cmd: Any, max_steps: int | None = None) -> int:
    """Control steps of one trajectory set: the whole clip, or ``max_steps`` of it."""
    return cmd.num_frames - 1 if max_steps is None else min(max_steps, cmd.num_frames - 1)


def run_set(env: ManagerBasedRLEnv, policy: Callable[[Any], torch.Tensor], name: str,
            key_joint: str, max_steps: int | None = None,
            on_step: Callable[[Any, Any, torch.Tensor], None] | None = None,
            progress: Any | None = None, stop_when_all_ended: bool = True) -> Rollout:
    """One episode per world over the whole clip (frame 0 to the end). ``progress``: a
    ``tqdm`` bar told of each step and, now and then, of the episodes ended early.

    Once every episode has ended the set stops (``stop_when_all_ended``): the steps after
    count for no episode (every metric reads the steps where ``alive``), so the rollout is
    shorter and the metrics are the same."""
    cmd = env.command_manager.term_of("motion", ContactMotionCommand)
    obs = start_set(env, name)
    steps = set_steps(cmd, max_steps)
    jidx = env.robot.joint_names.index(key_joint)
    pelvis = list(cmd.clip_body_names).index(env.cfg.robot.root_body)
    parts = tuple(cmd.part_names.index(p) for p in cmd.clip.metadata["target_parts"])
    alive = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)
    failed = torch.zeros_like(alive)
    free = env.scene.free_objects  # object displacement: every object contact can move
    rec: dict[str, list[torch.Tensor]] = {k: [] for k in
                                          ("alive", "force", "body", "ref", "tau", "obj")}
    with torch.inference_mode():
        for _ in range(steps):
            actions = policy(obs)
            if on_step is not None:
                on_step(env, obs, alive)
            tracked = cmd.frame.clone()  # the frame this step's rewards score
            obs, _, dones, extras = env.step(actions)
            rec["alive"].append(alive.clone())
            rec["force"].append(cmd.contacts.force())
            rec["body"].append(cmd.robot_body_pos_w.clone())
            rec["ref"].append(cmd.reference_around_robot(tracked)[0])
            rec["tau"].append(env.robot.applied_torque[:, jidx].clone())
            if free:
                rec["obj"].append(torch.stack([o.pos_w for o in free], dim=1))  # (N, K, 3)
            failed |= alive & dones & ~extras["time_outs"]
            alive &= ~dones
            if progress is not None:
                progress.update(1)
                if progress.n % 25 == 0 and not progress.disable:
                    progress.set_postfix(ended=int((~alive).sum()), failed=int(failed.sum()))
            if stop_when_all_ended and not bool(alive.any()):
                if progress is not None:
                    progress.update(steps - len(rec["alive"]))
                    progress.set_postfix(ended=env.num_envs, failed=int(failed.sum()))
                break

    def stack(k: str) -> np.ndarray:
        return torch.stack(rec[k]).cpu().numpy()

    return Rollout(dt=env.step_dt, alive=stack("alive"), failed=failed.cpu().numpy(),
                   force=stack("force"), target_parts=parts, body_pos=stack("body"),
                   ref_body_pos=stack("ref"), pelvis_index=pelvis, key_torque=stack("tau"),
                   object_pos=stack("obj") if free else None)
