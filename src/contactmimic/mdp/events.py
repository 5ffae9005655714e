"""Event terms ``f(env, env_mask, **params)``; writes are masked (no host sync). Terms that
randomise model fields declare them (``@model_fields``): the env makes those per world."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from contactmimic.managers.event_manager import model_fields

if TYPE_CHECKING:
    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def _uniform(shape: tuple[int, ...], lo: float, hi: float,
             device: torch.device | str) -> torch.Tensor:
    return torch.rand(shape, device=device) * (hi - lo) + lo


def push_by_setting_velocity(
    env: ManagerBasedRLEnv, env_mask: torch.Tensor, velocity_range: dict[str, tuple[float, float]]
) -> None:
    """Add a random root velocity (world linear, body angular) to the worlds in the mask."""
    keys = ("x", "y", "z", "roll", "pitch", "yaw")
    lo, hi = env.constant(
        ("push_range", id(velocity_range)),
        lambda: torch.tensor(
            [[velocity_range.get(k, (0.0, 0.0))[i] for k in keys] for i in (0, 1)],
            device=env.device,
        ),
    )
    dv = torch.rand(env.num_envs, 6, device=env.device) * (hi - lo) + lo
    env.robot.add_root_velocity(env_mask, dv)


@model_fields("geom_friction")
def randomize_geom_friction(
    env: ManagerBasedRLEnv,
    env_mask: torch.Tensor,
    geom_names: list[str] | None,
    static_range: tuple[float, float],
) -> None:
    """Sliding friction per world.
    MuJoCo has one sliding coefficient; the static range of the paper is used for it."""
    import mujoco

    m = env.mj_model
    field = env.sim.model_field("geom_friction")

    def geom_ids() -> torch.Tensor:
        if geom_names is None:
            return torch.arange(m.ngeom, device=env.device)
        return torch.tensor(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in geom_names],
            device=env.device,
        )

    ids = env.constant(("geom_ids", None if geom_names is None else tuple(geom_names)), geom_ids)
    new = _uniform((field.shape[0], ids.numel()), *static_range, device=env.device)
    mask = env_mask[: field.shape[0], None]
    field[:, ids, 0] = torch.where(mask, new, field[:, ids, 0])


@model_fields("body_ipos")
def randomize_body_com(
    env: ManagerBasedRLEnv,
    env_mask: torch.Tensor,
    body_name: str,
    ranges: dict[str, tuple[float, float]],
) -> None:
    """Shift a body's centre of mass per world."""
    bid = int(env.robot.body_ids([body_name])[0])
    field = env.sim.model_field("body_ipos")
    base = env.constant(("body_ipos", bid), lambda: torch.as_tensor(
        env.mj_model.body_ipos[bid], device=env.device, dtype=field.dtype))
    off = torch.stack(
        [
            _uniform((field.shape[0],), *ranges.get(k, (0.0, 0.0)), env.device)
            for k in ("x", "y", "z")
        ],
        dim=-1,
    )
    field[:, bid] = torch.where(env_mask[: field.shape[0], None], base + off, field[:, bid])


def randomize_default_joint_pos(
    env: ManagerBasedRLEnv, env_mask: torch.Tensor, offset_range: tuple[float, float]
) -> None:
    """Perturb the action offset (calibration error) per world."""
    base = env.constant("default_joint_pos", lambda: torch.tensor(
        env.cfg.robot.default_joint_pos, device=env.device))
    new = base + _uniform(tuple(env.default_joint_pos.shape), *offset_range, env.device)
    env.default_joint_pos[:] = torch.where(env_mask[:, None], new, env.default_joint_pos)


@model_fields("body_mass")
def randomize_body_mass(
    env: ManagerBasedRLEnv,
    env_mask: torch.Tensor,
    body_names: list[str] | None,
    scale_range: tuple[float, float],
) -> None:
    """Scale body masses per world; None = the robot's links."""
    m = env.mj_model
    field = env.sim.model_field("body_mass")

    def bodies() -> tuple[torch.Tensor, torch.Tensor]:
        if body_names is None:
            root = env.robot.root_body_id
            ids = [b for b in range(m.nbody) if m.body_rootid[b] == root]
        else:
            ids = [m.body(b).id for b in body_names]
        return (torch.tensor(ids, device=env.device),
                torch.as_tensor(m.body_mass[ids], device=env.device, dtype=field.dtype))

    # built once: the draw runs inside the env step at resets (no host copies there)
    idx, base = env.constant(("body_mass", None if body_names is None else tuple(body_names)),
                             bodies)
    scale = _uniform((field.shape[0], idx.numel()), *scale_range, env.device)
    field[:, idx] = torch.where(env_mask[: field.shape[0], None], base * scale, field[:, idx])


@model_fields("dof_frictionloss")
def randomize_joint_friction(
    env: ManagerBasedRLEnv, env_mask: torch.Tensor, range: tuple[float, float]
) -> None:
    """Joint (dof) friction loss of the robot's hinges per world."""
    field = env.sim.model_field("dof_frictionloss")
    idx = env.robot.joint_dof_idx
    new = _uniform((field.shape[0], idx.numel()), *range, env.device)
    field[:, idx] = torch.where(env_mask[: field.shape[0], None], new, field[:, idx])
