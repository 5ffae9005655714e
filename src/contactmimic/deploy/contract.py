"""The policy's deployment contract, parsed from its ONNX metadata (docs/deploy.md).

Only numpy and the standard library: a missing, unknown or malformed field is one
``DeployContractError`` line naming it."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from contactmimic.errors import ContactMimicError
from contactmimic.mdp.deploy_terms import OBSERVATION_KINDS as OBSERVATION_KINDS
from contactmimic.mdp.deploy_terms import OBSERVATION_SOURCES as OBSERVATION_SOURCES

CONTRACT_VERSION = "1"

SOURCES = ("encoder", "imu", "reference", "command", "estimate")
"""Where a deployed robot gets an observation term's values: its joint encoders, its IMU
(angular velocity, orientation), the pre-recorded reference, the operator's command (the
contact label) or the controller's own output (the last action), or an estimate of what the
G1 does not measure (the anchor's world position and heading, the base's linear velocity:
motion capture or a state estimator)."""

REQUIRED = (
    "contract_version", "task", "joint_names", "kp", "kd", "effort", "action_scale",
    "default_joint_pos", "joint_target_limits", "observation_layout", "observation_terms",
    "control_dt", "physics_dt", "root_body", "anchor_body", "keypoint_bodies", "clip",
    "failure",
)
CONTACT_FIELDS = (
    "contact_bodies", "contact_parts", "target_bodies", "target_parts", "contact_geoms",
    "part_geoms", "contact_threshold_N", "object_body",
)
"""Present together, for policies of contact tasks."""


class DeployContractError(ContactMimicError):
    """The ONNX file's metadata does not describe a policy the deploy check can run."""


@dataclass(frozen=True)
class ObservationTerm:
    name: str
    kind: str
    width: int
    clip: tuple[float, float] | None = None
    scale: float | None = None

    @property
    def sources(self) -> tuple[str, ...]:
        """Where a deployed robot gets the term's values (``OBSERVATION_SOURCES``)."""
        return OBSERVATION_SOURCES[self.kind]

    @property
    def needs_estimate(self) -> bool:
        return "estimate" in self.sources


@dataclass(frozen=True)
class ContactSpec:
    bodies: tuple[str, ...]
    parts: tuple[str, ...]
    target_bodies: tuple[str, ...]
    target_parts: tuple[str, ...]
    body_geoms: dict[str, tuple[str, ...]]
    part_geoms: dict[str, tuple[str, ...]]
    threshold: float
    object_body: str

    def task_mask(self) -> np.ndarray:
        """(B, P) 1 on the task pairs (target bodies x target parts)."""
        mask = np.zeros((len(self.bodies), len(self.parts)), dtype=np.float32)
        for b in self.target_bodies:
            for p in self.target_parts:
                mask[self.bodies.index(b), self.parts.index(p)] = 1.0
        return mask


@dataclass(frozen=True)
class PolicyContract:
    task: str
    joint_names: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    effort: np.ndarray
    action_scale: np.ndarray
    default_joint_pos: np.ndarray
    joint_target_limits: np.ndarray  # (J, 2)
    terms: tuple[ObservationTerm, ...]
    control_dt: float
    physics_dt: float
    root_body: str
    anchor_body: str
    keypoint_bodies: tuple[str, ...]
    clip: str
    failure: dict[str, Any] = field(default_factory=dict)
    contact: ContactSpec | None = None

    @property
    def obs_dim(self) -> int:
        return sum(t.width for t in self.terms)

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def estimated_terms(self) -> tuple[ObservationTerm, ...]:
        """The actor's terms that need an estimate of the robot's world state."""
        return tuple(t for t in self.terms if t.needs_estimate)


def require_onboard(contract: PolicyContract, what: str = "the policy") -> None:
    """Refuse a contract whose actor needs what the G1 does not measure: one line naming the
    terms (``cm-deploy-check --onboard``, ``cm-deploy --dds``)."""
    bad = contract.estimated_terms()
    if bad:
        names = ", ".join(f"{t.name} ({t.kind})" for t in bad)
        raise DeployContractError(
            f"{what} ({contract.task}) is not onboard-only: its observation needs an estimate "
            f"of the robot's world state in {names}; train the task's -Onboard variant "
            "(docs/deploy.md)")


def _load(meta: dict[str, str], key: str) -> Any:
    try:
        return json.loads(meta[key])
    except (json.JSONDecodeError, TypeError) as exc:
        raise DeployContractError(
            f"metadata field '{key}' is not valid JSON ({exc}); re-export the policy "
            "(tools/ship_policy.py or cm-play --export-onnx)") from exc


def _vector(meta: dict[str, str], key: str, n: int) -> np.ndarray:
    v = np.asarray(_load(meta, key), dtype=np.float64)
    if v.shape != (n,):
        raise DeployContractError(
            f"metadata field '{key}' has shape {v.shape}, expected ({n},) (one per joint)")
    return v


def _float(meta: dict[str, str], key: str) -> float:
    try:
        return float(meta[key])
    except ValueError as exc:
        raise DeployContractError(f"metadata field '{key}' is not a number: {meta[key]!r}") \
            from exc


def _terms(meta: dict[str, str]) -> tuple[ObservationTerm, ...]:
    out = []
    for t in _load(meta, "observation_terms"):
        kind = str(t.get("kind", ""))
        if kind not in OBSERVATION_KINDS:
            raise DeployContractError(
                f"observation term '{t.get('name')}' is of kind '{kind}', which the deploy "
                f"check does not know (known: {', '.join(OBSERVATION_KINDS)}); give it a "
                "numpy twin in contactmimic/deploy/observation.py or drop it from the task")
        clip = t.get("clip")
        out.append(ObservationTerm(
            name=str(t["name"]), kind=kind, width=int(t["width"]),
            clip=(float(clip[0]), float(clip[1])) if clip else None,
            scale=None if t.get("scale") is None else float(t["scale"])))
    layout = [(str(n), int(w)) for n, w in _load(meta, "observation_layout")]
    if layout != [(t.name, t.width) for t in out]:
        raise DeployContractError(
            "metadata fields 'observation_layout' and 'observation_terms' disagree; re-export "
            "the policy")
    return tuple(out)


def parse_contract(meta: dict[str, str]) -> PolicyContract:
    """The contract of an ONNX file's metadata (``{key: value}`` strings)."""
    known = set(REQUIRED) | set(CONTACT_FIELDS)
    missing = [k for k in REQUIRED if k not in meta]
    if missing:
        raise DeployContractError(
            f"metadata field '{missing[0]}' is missing from the ONNX file; export it with "
            "this version of contactmimic (tools/ship_policy.py or cm-play --export-onnx)")
    unknown = sorted(set(meta) - known)
    if unknown:
        raise DeployContractError(
            f"metadata field '{unknown[0]}' is unknown to contract version "
            f"{CONTRACT_VERSION}; use the deploy check of the contactmimic that exported it")
    if meta["contract_version"] != CONTRACT_VERSION:
        raise DeployContractError(
            f"metadata field 'contract_version' is {meta['contract_version']!r}; this deploy "
            f"check reads version {CONTRACT_VERSION}")
    joints = tuple(meta["joint_names"].split(","))
    n = len(joints)
    limits = np.asarray(_load(meta, "joint_target_limits"), dtype=np.float64)
    if limits.shape != (n, 2):
        raise DeployContractError(
            f"metadata field 'joint_target_limits' has shape {limits.shape}, expected ({n}, 2)")
    contact = None
    present = [k for k in CONTACT_FIELDS if k in meta]
    if present:
        absent = [k for k in CONTACT_FIELDS if k not in meta]
        if absent:
            raise DeployContractError(
                f"metadata field '{absent[0]}' is missing (the contact fields come together)")
        contact = ContactSpec(
            bodies=tuple(_load(meta, "contact_bodies")),
            parts=tuple(_load(meta, "contact_parts")),
            target_bodies=tuple(_load(meta, "target_bodies")),
            target_parts=tuple(_load(meta, "target_parts")),
            body_geoms={k: tuple(v) for k, v in _load(meta, "contact_geoms").items()},
            part_geoms={k: tuple(v) for k, v in _load(meta, "part_geoms").items()},
            threshold=_float(meta, "contact_threshold_N"),
            object_body=meta["object_body"],
        )
    terms = _terms(meta)
    if contact is None and any(t.kind == "contact_command" for t in terms):
        raise DeployContractError(
            "metadata field 'contact_bodies' is missing but the observation has a "
            "contact_command term")
    return PolicyContract(
        task=meta["task"], joint_names=joints,
        kp=_vector(meta, "kp", n), kd=_vector(meta, "kd", n),
        effort=_vector(meta, "effort", n), action_scale=_vector(meta, "action_scale", n),
        default_joint_pos=_vector(meta, "default_joint_pos", n), joint_target_limits=limits,
        terms=terms, control_dt=_float(meta, "control_dt"),
        physics_dt=_float(meta, "physics_dt"), root_body=meta["root_body"],
        anchor_body=meta["anchor_body"], keypoint_bodies=tuple(_load(meta, "keypoint_bodies")),
        clip=meta["clip"], failure=dict(_load(meta, "failure")), contact=contact)
