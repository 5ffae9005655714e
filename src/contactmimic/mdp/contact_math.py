"""The paper's contact-aware reward arithmetic (section 3.1) on batched tensors.

Inputs are per (body, part) pair, flattened or not: ``target`` is the reference label
c̄ in {0, 1}, ``actual`` the simulated contact c in {0, 1} (|F| > 1 N), ``distance`` d(b, p)
from the body origin to the part surface. A ``valid`` mask selects the pairs that count
(the task-relevant pairs); the sets are S+ = {valid, target = 1}, S- = {valid, target = 0}.
Rates over an empty set count as 1 (so TPR = 1 with nothing to touch, TNR = 1 with nothing
to avoid); the distance terms follow the same rule (r+ = 1 over an empty S+, r- = 0 over an
empty S-).
"""

from __future__ import annotations

import torch


def _set(target: torch.Tensor, valid: torch.Tensor | None, positive: bool) -> torch.Tensor:
    """S+ (``positive``) or S- as 0/1 weights per flattened pair; only the one asked for
    is built."""
    t = target.flatten(1).float()
    members = t if positive else 1.0 - t
    if valid is None:
        return members
    v = valid.float()
    v = (v[None] if v.dim() == target.dim() - 1 else v).flatten(1).expand_as(t)
    return members * v


def _rate(hits: torch.Tensor, members: torch.Tensor) -> torch.Tensor:
    """sum(hits over members) / |members|, 1 where the set is empty."""
    n = members.sum(-1)
    return torch.where(n > 0, (hits * members).sum(-1) / n.clamp(min=1.0), 1.0)


def true_positive_rate(target: torch.Tensor, actual: torch.Tensor,
                       valid: torch.Tensor | None = None) -> torch.Tensor:
    pos = _set(target, valid, positive=True)
    return _rate(actual.flatten(1).float(), pos)


def true_negative_rate(target: torch.Tensor, actual: torch.Tensor,
                       valid: torch.Tensor | None = None) -> torch.Tensor:
    neg = _set(target, valid, positive=False)
    return _rate(1.0 - actual.flatten(1).float(), neg)


def label_match(target: torch.Tensor, actual: torch.Tensor, mode: str = "balanced",
                fp_weight: float = 1.0, valid: torch.Tensor | None = None) -> torch.Tensor:
    """r_lm: ``balanced`` = (TPR + TNR) / 2; ``tp_fp`` = TPR - fp_weight * FPR."""
    tpr = true_positive_rate(target, actual, valid)
    tnr = true_negative_rate(target, actual, valid)
    if mode == "balanced":
        return 0.5 * (tpr + tnr)
    if mode == "tp_fp":
        return tpr - fp_weight * (1.0 - tnr)
    raise ValueError(f"label_match mode '{mode}': use 'balanced' or 'tp_fp'")


def body_labels(target: torch.Tensor, actual: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(target, actual) per body from (N, B, P) pairs: a body is labelled on where any of its
    parts is, and counts as in contact where it touches a part labelled on (label on) or any
    part at all (label off). So a labelled body is right only on its labelled part, and an
    unlabelled one only where it touches nothing: the balanced accuracy over bodies of the
    authors' release (its ``contact_label_match``), where the pair form would dilute one
    wrong body over all of its parts."""
    on = target > 0.5
    touching = actual > 0.5
    body_on = on.any(-1)
    hit = (on & touching).any(-1)
    body_touching = torch.where(body_on, hit, touching.any(-1))
    return body_on.float(), body_touching.float()


def body_label_match(target: torch.Tensor, actual: torch.Tensor, mode: str = "balanced",
                     fp_weight: float = 1.0) -> torch.Tensor:
    """r_lm over bodies (``body_labels``) instead of (body, part) pairs; the same modes and
    empty-set rule as ``label_match``."""
    body_target, body_actual = body_labels(target, actual)
    return label_match(body_target, body_actual, mode=mode, fp_weight=fp_weight)


def contact_distance(target: torch.Tensor, distance: torch.Tensor, sigma: float = 0.2,
                     delta: float = 0.05, valid: torch.Tensor | None = None) -> torch.Tensor:
    """r_cd = r+ + r-: r+ = mean over S+ of exp(-d^2 / (2 sigma^2)); r- = -(fraction of S-
    with d < delta)."""
    return (distance_attraction(target, distance, sigma, valid)
            + distance_penalty(target, distance, delta, valid))


def distance_attraction(target: torch.Tensor, distance: torch.Tensor, sigma: float = 0.2,
                        valid: torch.Tensor | None = None) -> torch.Tensor:
    """r+ = mean over S+ of exp(-d^2 / (2 sigma^2)) (1 over an empty S+)."""
    pos = _set(target, valid, positive=True)
    return _rate(torch.exp(-(distance.flatten(1) ** 2) / (2.0 * sigma**2)), pos)


def distance_penalty(target: torch.Tensor, distance: torch.Tensor, delta: float = 0.05,
                     valid: torch.Tensor | None = None) -> torch.Tensor:
    """r- = -(fraction of S- with d < delta) (0 over an empty S-)."""
    neg = _set(target, valid, positive=False)
    n_neg = neg.sum(-1)
    close = (distance.flatten(1) < delta).float()
    return -torch.where(n_neg > 0, (close * neg).sum(-1) / n_neg.clamp(min=1.0), 0.0)
