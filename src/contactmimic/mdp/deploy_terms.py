"""What a term tells the deployment contract (``rl/deploy_contract.py``, docs/deploy.md)
about itself, declared on its function, so the contract is read off any task's terms:

- ``@deploy_observation("reference_anchor_pos_b")``: the contract's name of an observation
  term (one of ``OBSERVATION_KINDS``, which a deploy controller knows how to build), and
  with it the term's sources on a robot (``OBSERVATION_SOURCES``: encoder, imu, reference,
  command, estimate; ``observation_sources``); a term without one is exported as
  ``python:<module>.<name>``, which the deploy check names as unsupported;
- ``@deploy_failure(describe)``: a termination whose threshold the deploy check judges
  failure by; ``describe(params)`` gives its fields of the contract's ``failure`` (e.g.
  ``{"anchor_height_m": 0.25}``) from the term's parameters.

The observation kinds and their sources live here, in the terms' layer, so that terms need
neither the deploy code nor the runner's (``deploy/contract.py`` and ``rl/deploy_terms.py``
re-export them).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from contactmimic.errors import ContactMimicError

F = TypeVar("F", bound=Callable[..., Any])
FailureFields = Callable[[Mapping[str, Any]], dict[str, Any]]

OBSERVATION_SOURCES: dict[str, tuple[str, ...]] = {
    "reference_joint_command": ("reference",),
    "reference_anchor_pos_b": ("reference", "estimate"),
    "reference_anchor_ori_b": ("reference", "estimate"),
    "base_lin_vel_b": ("estimate",),
    "base_ang_vel_b": ("imu",),
    "projected_gravity_b": ("imu",),
    "joint_pos_rel": ("encoder",),
    "joint_pos": ("encoder",),
    "joint_vel": ("encoder",),
    "last_action": ("command",),
    "reference_keypoints_b": ("reference", "estimate"),
    "reference_keypoints_relative_b": ("reference", "estimate"),
    "contact_command": ("command",),
    "reference_anchor_ori_start_b": ("reference", "imu", "encoder"),
    "reference_keypoints_anchor_b": ("reference", "imu", "encoder"),
}
"""The sources of each observation term a contract may name (docs/deploy.md defines each):
``reference_anchor_ori_b`` compares world headings and ``reference_keypoints_b`` /
``reference_keypoints_relative_b`` / ``reference_anchor_pos_b`` the anchor's world position,
which the robot does not measure; the ``_start_b`` / ``_anchor_b`` terms read the anchor's
orientation from the IMU and the encoders (the waist joints) with the heading taken relative
to the episode's start."""

OBSERVATION_KINDS = tuple(OBSERVATION_SOURCES)
"""The observation terms a contract may name."""


def deploy_observation(kind: str) -> Callable[[F], F]:
    """Name an observation function's kind in the contract (decorator)."""
    if kind not in OBSERVATION_KINDS:
        raise ContactMimicError(
            f"deploy observation kind {kind!r} is not in the contract; use one of "
            f"{', '.join(OBSERVATION_KINDS)} (mdp/deploy_terms.py)")

    def declare(func: F) -> F:
        func.deploy_observation = kind  # type: ignore[attr-defined]  # a term's own attribute
        return func

    return declare


def observation_sources(func: object) -> tuple[str, ...]:
    """Where a robot gets an observation term's values (``OBSERVATION_SOURCES``); ``()``
    for a term the contract does not define."""
    return OBSERVATION_SOURCES.get(observation_kind(func), ())


def deploy_failure(describe: FailureFields) -> Callable[[F], F]:
    """Declare a termination function's ``failure`` fields of the contract (decorator)."""

    def declare(func: F) -> F:
        func.deploy_failure = describe  # type: ignore[attr-defined]  # a term's own attribute
        return func

    return declare


def observation_kind(func: object) -> str:
    """The contract name of an observation term, or ``python:<module>.<name>`` for a term
    the contract does not define (a deploy check then names it as unsupported)."""
    kind = getattr(func, "deploy_observation", None)
    if isinstance(kind, str):
        return kind
    return f"python:{getattr(func, '__module__', '?')}.{getattr(func, '__qualname__', func)}"


def failure_fields(func: object, params: Mapping[str, Any]) -> dict[str, Any]:
    """The ``failure`` fields of a termination term (none for a term that declares none)."""
    describe: FailureFields | None = getattr(func, "deploy_failure", None)
    return {} if describe is None else describe(params)
