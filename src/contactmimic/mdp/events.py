"""Event terms ``f(env, env_mask, **params)``; writes are masked (no host sync)."""

from __future__ import annotations

from typing import Any

import torch


def _uniform(shape: tuple[int, ...], lo: float, hi: float, device: Any) -> torch.Tensor:
    return torch.rand(shape, device=device) * (hi - lo) + lo


def push_by_setting_velocity(
    env: Any, env_mask: torch.Tensor, velocity_range: dict[str, tuple[float, float]]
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
    d = env.robot.root_dof_adr
    env.sim.qvel[:, d : d + 6] += dv * env_mask[:, None].float()


def randomize_geom_friction(
    env: Any,
    env_mask: torch.Tensor,
    geom_names: list[str] | None,
    static_range: tuple[float, float],
) -> None:
    """Sliding friction per world (needs 'geom_friction' in SimCfg.per_world_fields).
    MuJoCo has one sliding coefficient; the static range of the paper is used for it."""
    import mujoco

    m = env.mj_model
    field = env.sim.model_field("geom_friction")
    if geom_names is None:
        ids = torch.arange(m.ngeom, device=env.device)
    else:
        ids = torch.tensor(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in geom_names],
            device=env.device,
        )
    new = _uniform((field.shape[0], ids.numel()), *static_range, device=env.device)
    mask = env_mask[: field.shape[0], None]
    field[:, ids, 0] = torch.where(mask, new, field[:, ids, 0])


def randomize_body_com(
    env: Any, env_mask: torch.Tensor, body_name: str, ranges: dict[str, tuple[float, float]]
) -> None:
    """Shift a body's centre of mass per world (needs 'body_ipos' per world)."""
    bid = int(env.robot.body_ids([body_name])[0])
    field = env.sim.model_field("body_ipos")
    base = torch.as_tensor(env.mj_model.body_ipos[bid], device=env.device, dtype=field.dtype)
    off = torch.stack(
        [
            _uniform((field.shape[0],), *ranges.get(k, (0.0, 0.0)), env.device)
            for k in ("x", "y", "z")
        ],
        dim=-1,
    )
    field[:, bid] = torch.where(env_mask[: field.shape[0], None], base + off, field[:, bid])


def randomize_default_joint_pos(
    env: Any, env_mask: torch.Tensor, offset_range: tuple[float, float]
) -> None:
    """Perturb the action offset (calibration error) per world."""
    base = torch.tensor(env.cfg.robot.default_joint_pos, device=env.device)
    new = base + _uniform(tuple(env.default_joint_pos.shape), *offset_range, env.device)
    env.default_joint_pos[:] = torch.where(env_mask[:, None], new, env.default_joint_pos)


def randomize_body_mass(env: Any, env_mask: torch.Tensor, body_names: list[str] | None,
                        scale_range: tuple[float, float]) -> None:
    """Scale body masses per world (needs 'body_mass' per world); None = the robot's links."""
    m = env.mj_model
    field = env.sim.model_field("body_mass")
    if body_names is None:
        root = env.robot.root_body_id
        ids = [b for b in range(m.nbody) if m.body_rootid[b] == root]
    else:
        ids = [m.body(b).id for b in body_names]
    idx = torch.tensor(ids, device=env.device)
    base = torch.as_tensor(m.body_mass[ids], device=env.device, dtype=field.dtype)
    scale = _uniform((field.shape[0], len(ids)), *scale_range, env.device)
    field[:, idx] = torch.where(env_mask[: field.shape[0], None], base * scale, field[:, idx])


def randomize_joint_friction(env: Any, env_mask: torch.Tensor, range: tuple[float, float]
                             ) -> None:
    """Joint (dof) friction loss of the robot's hinges per world (needs 'dof_frictionloss')."""
    field = env.sim.model_field("dof_frictionloss")
    idx = env.robot.joint_dof_idx
    new = _uniform((field.shape[0], idx.numel()), *range, env.device)
    field[:, idx] = torch.where(env_mask[: field.shape[0], None], new, field[:, idx])
