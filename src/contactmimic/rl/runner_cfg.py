"""PPO / runner settings (the paper's hyperparameter table) as a dataclass, turned into
the dict that rsl-rl 5.x's ``OnPolicyRunner`` takes."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class PPOCfg:
    learning_rate: float = 1e-3
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    gamma: float = 0.99
    lam: float = 0.95
    clip_param: float = 0.2
    num_mini_batches: int = 4
    num_learning_epochs: int = 5
    entropy_coef: float = 5e-3
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    use_clipped_value_loss: bool = True


@dataclass
class RunnerCfg:
    experiment_name: str = "contactmimic"
    num_steps_per_env: int = 24
    max_iterations: int = 30_000
    save_interval: int = 500
    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    init_noise_std: float = 1.0
    empirical_normalization: bool = True
    algorithm: PPOCfg = field(default_factory=PPOCfg)

    def to_rsl_rl(self, run_name: str = "") -> dict[str, Any]:
        def model(hidden: tuple[int, ...], stochastic: bool) -> dict[str, Any]:
            cfg: dict[str, Any] = {
                "class_name": "MLPModel",
                "hidden_dims": list(hidden),
                "activation": self.activation,
                "obs_normalization": self.empirical_normalization,
            }
            if stochastic:
                cfg["distribution_cfg"] = {
                    "class_name": "GaussianDistribution",
                    "init_std": self.init_noise_std,
                    "std_type": "scalar",
                }
            return cfg

        return {
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": self.save_interval,
            "run_name": run_name,
            "logger": "tensorboard",
            "obs_groups": {"actor": ["actor"], "critic": ["critic"]},
            "actor": model(self.actor_hidden_dims, stochastic=True),
            "critic": model(self.critic_hidden_dims, stochastic=False),
            "algorithm": {"class_name": "PPO", **asdict(self.algorithm)},
        }
