"""Contact-aware reward arithmetic against hand computation (both modes, empty sets)."""

from __future__ import annotations

import math

import pytest
import torch

from contactmimic.mdp.contact_math import contact_distance, label_match

# 3 worlds x 4 (body, part) pairs
TARGET = torch.tensor([[1, 1, 0, 0],   # S+ = {0, 1}, S- = {2, 3}
                       [0, 0, 0, 0],   # S+ empty
                       [1, 1, 1, 1]])  # S- empty
ACTUAL = torch.tensor([[1, 0, 1, 0],
                       [0, 1, 0, 0],
                       [1, 1, 0, 1]])


def test_balanced_accuracy_by_hand() -> None:
    r = label_match(TARGET, ACTUAL, mode="balanced")
    # world 0: TPR 1/2, TNR 1/2 -> 0.5; world 1: TPR 1 (empty), TNR 3/4 -> 0.875;
    # world 2: TPR 3/4, TNR 1 (empty) -> 0.875
    assert torch.allclose(r, torch.tensor([0.5, 0.875, 0.875]))


def test_tp_minus_fp_by_hand() -> None:
    r = label_match(TARGET, ACTUAL, mode="tp_fp", fp_weight=1.0)
    # world 0: 1/2 - 1/2 = 0; world 1: 1 - 1/4 = 0.75; world 2: 3/4 - 0 = 0.75
    assert torch.allclose(r, torch.tensor([0.0, 0.75, 0.75]))
    r2 = label_match(TARGET, ACTUAL, mode="tp_fp", fp_weight=2.0)
    assert torch.allclose(r2, torch.tensor([-0.5, 0.5, 0.75]))


def test_valid_mask_restricts_the_sets() -> None:
    valid = torch.tensor([True, False, True, False])  # only pairs 0 and 2 count
    r = label_match(TARGET, ACTUAL, mode="balanced", valid=valid)
    # world 0: S+ {0} hit -> 1, S- {2} touched -> TNR 0 -> 0.5
    # world 1: S+ empty -> 1, S- {0, 2} none touched -> 1 -> 1.0
    # world 2: S+ {0, 2}: 1 of 2 -> 0.5, S- empty -> 1 -> 0.75
    assert torch.allclose(r, torch.tensor([0.5, 1.0, 0.75]))


def test_contact_distance_by_hand() -> None:
    d = torch.tensor([[0.0, 0.2, 0.01, 0.3],
                      [0.02, 0.04, 0.06, 1.0],
                      [0.1, 0.1, 0.1, 0.1]])
    r = contact_distance(TARGET, d, sigma=0.2, delta=0.05)
    e = math.exp(-(0.2**2) / (2 * 0.2**2))
    w0 = 0.5 * (1.0 + e) - 0.5          # one of S- = {0.01, 0.3} is closer than 5 cm
    w1 = 1.0 - 2.0 / 4.0                # S+ empty -> 1; S- has 0.02, 0.04 < 0.05
    w2 = math.exp(-(0.1**2) / (2 * 0.2**2))  # S- empty -> no penalty
    assert torch.allclose(r, torch.tensor([w0, w1, w2]), atol=1e-6)


def test_unknown_mode_is_rejected() -> None:
    with pytest.raises(ValueError, match="balanced"):
        label_match(TARGET, ACTUAL, mode="f1")
