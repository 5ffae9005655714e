"""Linear probe: is the runtime task contact linearly decodable from the policy input, and
from its second hidden layer? (Logistic regression, train/test split by episode.)"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from contactmimic.managers.command_protocols import ContactReference

if TYPE_CHECKING:
    from tensordict import TensorDict

    from contactmimic.envs.rl_env import ManagerBasedRLEnv


def f1(pred: np.ndarray, y: np.ndarray) -> float:
    tp = float((pred & y).sum())
    fp = float((pred & ~y).sum())
    fn = float((~pred & y).sum())
    return 2 * tp / max(2 * tp + fp + fn, 1.0)


def logistic_f1(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray,
                y_test: np.ndarray, steps: int = 300, seed: int = 0) -> float:
    """Test F1 of an L2-regularised logistic regression trained with Adam."""
    g = torch.Generator().manual_seed(seed)
    xt = torch.as_tensor(x_train, dtype=torch.float32)
    mu, sd = xt.mean(0), xt.std(0).clamp(min=1e-6)
    xt = (xt - mu) / sd
    yt = torch.as_tensor(y_train, dtype=torch.float32)
    w = (torch.randn(xt.shape[1], generator=g) * 0.01).requires_grad_()
    b = torch.zeros(1, requires_grad=True)
    pos = float(yt.mean().clamp(1e-3, 1 - 1e-3))
    weight = torch.where(yt > 0.5, 0.5 / pos, 0.5 / (1 - pos))  # balance the classes
    opt = torch.optim.Adam([w, b], lr=0.05)
    for _ in range(steps):
        opt.zero_grad()
        logit = xt @ w + b
        loss = (torch.nn.functional.binary_cross_entropy_with_logits(
            logit, yt, reduction="none") * weight).mean() + 1e-3 * (w**2).sum()
        loss.backward()
        opt.step()
    with torch.no_grad():
        xs = (torch.as_tensor(x_test, dtype=torch.float32) - mu) / sd
        pred = ((xs @ w + b) > 0).numpy()
    return f1(pred, y_test.astype(bool))


class ProbeRecorder:
    """Hooks the actor's second hidden layer; records inputs, activations, runtime task
    contact and the commanded label per step and world."""

    def __init__(self, actor: Any) -> None:  # Any: rsl-rl's actor, its mlp and normalizer
        acts = [i for i, m in enumerate(actor.mlp) if not isinstance(m, torch.nn.Linear)]
        self.layer = actor.mlp[acts[1]]  # output of the second hidden layer's activation
        self._last: torch.Tensor | None = None
        self.layer.register_forward_hook(self._hook)
        self.normalizer = actor.obs_normalizer
        self.rows: dict[str, list[np.ndarray]] = {"x": [], "h": [], "y": [], "label": [],
                                                  "world": []}

    def _hook(self, _module: torch.nn.Module, _inp: tuple[torch.Tensor, ...],
              out: torch.Tensor) -> None:
        self._last = out.detach()

    def after_policy(self, env: ManagerBasedRLEnv, obs: TensorDict, alive: torch.Tensor) -> None:
        """Record the step of every world whose episode is still running."""
        cmd = env.command_manager.find(ContactReference)
        keep = alive.cpu().numpy()
        mask = cmd.task_mask.bool()
        touching = cmd.contacts.in_contact()[:, mask].any(-1)
        label = (cmd.target_labels[:, mask] > 0.5).any(-1)
        self.rows["x"].append(obs["actor"].detach().cpu().numpy()[keep])
        if self._last is None:
            raise RuntimeError("the probe hook has not seen a policy call yet")
        self.rows["h"].append(self._last.cpu().numpy()[keep])
        self.rows["y"].append(touching.cpu().numpy()[keep])
        self.rows["label"].append(label.cpu().numpy()[keep])
        self.rows["world"].append(np.arange(env.num_envs)[keep])

    def report(self, test_fraction: float = 0.3, seed: int = 0) -> dict[str, float]:
        x, h, y, lab, world = (np.concatenate(self.rows[k]) for k in
                               ("x", "h", "y", "label", "world"))
        rng = np.random.default_rng(seed)
        worlds = np.unique(world)
        test_worlds = rng.choice(worlds, max(1, int(len(worlds) * test_fraction)),
                                 replace=False)
        test = np.isin(world, test_worlds)
        y = y.astype(bool)
        p = float(y[test].mean()) if test.any() else float("nan")
        return {
            "samples": len(y), "positive_rate": p,
            "chance_f1": 2 * p / (1 + p) if p == p else float("nan"),
            "reference_label_f1": f1(lab[test].astype(bool), y[test]),
            "input_f1": logistic_f1(x[~test], y[~test], x[test], y[test]),
            "layer2_f1": logistic_f1(h[~test], y[~test], h[test], y[test]),
        }
