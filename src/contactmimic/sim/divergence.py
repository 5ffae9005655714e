"""Per-world divergence guard: worlds whose physics blew up are flagged and put back to a
finite state, on the device, inside the physics step.

Contact-rich scenes with randomised masses and frictions occasionally diverge: one world
out of thousands gets a NaN or an exploding velocity. Left alone, that world's NaN reaches
the observations, the rewards and the runner's normaliser and the whole run is lost. The
guard runs after the last substep, before the contact forces are read and before the
kinematics pass, so body poses, contact forces and every term computed from them stay
finite in every world. It only writes the flagged worlds (one thread per world, no host
sync, fixed shapes), so the other worlds are bit-identical to a step without the fault.
The flag is a persistent ``(num_worlds,)`` buffer; the env terminates the flagged worlds
(the ``diverged`` termination) and its masked reset then restores them properly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch
import warp as wp

if TYPE_CHECKING:
    import mujoco_warp as mjw


@dataclass
class DivergenceCfg:
    """When a world counts as diverged. A bound of ``math.inf`` checks finiteness only."""

    enabled: bool = True
    max_abs_qpos: float = 1e3
    """Largest |qpos| entry (m or rad); no episode walks a kilometre."""
    max_abs_qvel: float = 1e3
    """Largest |qvel| entry (m/s or rad/s); the G1 stays below ~50 under any action."""
    max_abs_qacc: float = 1e6
    """Largest |qacc| entry; impacts reach a few 1e3, a blow-up grows without bound."""
    warn_rate: float = 1e-3
    """Warn (one line per rollout) when more than this fraction of the rollout's
    world-steps diverged: an occasional fault is absorbed, a systematic one is a bug."""


@wp.kernel
def _flag_and_restore(
    qpos: wp.array2d(dtype=wp.float32),
    qvel: wp.array2d(dtype=wp.float32),
    qacc: wp.array2d(dtype=wp.float32),
    qacc_warmstart: wp.array2d(dtype=wp.float32),
    actuator_force: wp.array2d(dtype=wp.float32),
    safe_qpos: wp.array(dtype=wp.float32),
    max_abs_qpos: wp.float32,
    max_abs_qvel: wp.float32,
    max_abs_qacc: wp.float32,
    diverged: wp.array(dtype=wp.bool),
):
    w = wp.tid()
    bad = bool(False)  # noqa: UP018 -- warp: a variable the loops may change
    for i in range(qpos.shape[1]):
        x = qpos[w, i]
        if wp.isnan(x) or wp.abs(x) > max_abs_qpos:
            bad = True
    for i in range(qvel.shape[1]):
        v = qvel[w, i]
        a = qacc[w, i]
        if wp.isnan(v) or wp.abs(v) > max_abs_qvel or wp.isnan(a) or wp.abs(a) > max_abs_qacc:
            bad = True
    diverged[w] = bad
    if bad:  # a finite, resting state until the env's reset writes the episode's start
        for i in range(qpos.shape[1]):
            qpos[w, i] = safe_qpos[i]
        for i in range(qvel.shape[1]):
            qvel[w, i] = 0.0
            qacc[w, i] = 0.0
            qacc_warmstart[w, i] = 0.0
        for i in range(actuator_force.shape[1]):
            actuator_force[w, i] = 0.0


@wp.kernel
def _zero_diverged_contacts(
    nacon: wp.array(dtype=wp.int32),
    worldid: wp.array(dtype=wp.int32),
    diverged: wp.array(dtype=wp.bool),
    force: wp.array(dtype=wp.spatial_vector),
):
    c = wp.tid()
    # nested: warp's `and` evaluates both sides, and worldid past nacon is stale
    if c < nacon[0]:  # noqa: SIM102
        if diverged[worldid[c]]:
            force[c] = wp.spatial_vector()


class DivergenceGuard:
    """Flags and restores diverged worlds of one mujoco-warp ``Data`` (see module doc)."""

    def __init__(self, cfg: DivergenceCfg, safe_qpos: np.ndarray, wp_data: mjw.Data,
                 num_worlds: int, device: wp.Device) -> None:
        self.cfg = cfg
        self.data = wp_data
        self.num_worlds = num_worlds
        self._safe_qpos = wp.array(np.asarray(safe_qpos, dtype=np.float32), dtype=wp.float32,
                                   device=device)
        self._diverged = wp.zeros(num_worlds, dtype=wp.bool, device=device)
        self.diverged: torch.Tensor = wp.to_torch(self._diverged)
        """(num_worlds,) bool: the world diverged in the last physics step (persistent)."""
        self._bounds = tuple(wp.float32(_finite_or_max(b)) for b in (
            cfg.max_abs_qpos, cfg.max_abs_qvel, cfg.max_abs_qacc))

    def check(self) -> None:
        """Flag the diverged worlds and put them at rest in the safe configuration."""
        d = self.data
        wp.launch(
            _flag_and_restore,
            dim=self.num_worlds,
            inputs=[d.qpos, d.qvel, d.qacc, d.qacc_warmstart, d.actuator_force,
                    self._safe_qpos, *self._bounds, self._diverged],
        )

    def zero_contact_forces(self, contact_force: wp.array) -> None:
        """Zero the contact forces of the flagged worlds (computed from their bad state)."""
        d = self.data
        wp.launch(
            _zero_diverged_contacts,
            dim=contact_force.shape[0],
            inputs=[d.nacon, d.contact.worldid, self._diverged, contact_force],
        )


def _finite_or_max(bound: float) -> float:
    """Warp compares float32: an infinite bound becomes the largest float32."""
    return float(np.finfo(np.float32).max) if math.isinf(bound) else float(bound)
