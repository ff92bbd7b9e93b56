"""Agent (rsl-rl 5.5.1 runner / PPO) configuration of the tasks as plain dataclasses (Table IV).

The dataclasses mirror rsl-rl's ``train_cfg`` dict one to one, so ``to_plain(cfg)`` *is* the dict
``OnPolicyRunner`` takes (``class_name`` keys resolve the PPO / MLPModel / distribution classes);
:func:`hybridmimic_rl.rl.config.runner_dict` makes it. They live with the tasks (as an Isaac Lab
task carries its ``rsl_rl_ppo_cfg``) so that the registry needs nothing of ``rl/``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

TABLE_IV_HIDDEN = (1024, 512, 256, 256)  # Table IV: actor and critic size


@dataclass
class DistributionCfg:
    class_name: str = "GaussianDistribution"
    init_std: float = 1.0
    std_type: str = "scalar"


@dataclass
class ActorCfg:
    class_name: str = "MLPModel"
    hidden_dims: tuple[int, ...] = TABLE_IV_HIDDEN
    activation: str = "elu"
    obs_normalization: bool = True  # empirical observation normalisation
    distribution_cfg: DistributionCfg = field(default_factory=DistributionCfg)


@dataclass
class CriticCfg:
    class_name: str = "MLPModel"
    hidden_dims: tuple[int, ...] = TABLE_IV_HIDDEN
    activation: str = "elu"
    obs_normalization: bool = True


@dataclass
class PpoCfg:
    """PPO hyper-parameters; the values the paper lists (Table IV) are marked."""

    class_name: str = "PPO"
    learning_rate: float = 1e-3  # Table IV
    desired_kl: float = 0.01  # Table IV
    value_loss_coef: float = 1.0  # Table IV
    entropy_coef: float = 0.005  # Table IV
    clip_param: float = 0.2  # Table IV
    gamma: float = 0.99  # Table IV
    lam: float = 0.95  # Table IV
    schedule: str = "adaptive"
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    max_grad_norm: float = 1.0
    use_clipped_value_loss: bool = True
    normalize_advantage_per_mini_batch: bool = False


@dataclass
class RunnerCfg:
    """rsl-rl OnPolicyRunner config; ``obs_groups`` makes the actor-critic asymmetric."""

    num_steps_per_env: int = 24
    max_iterations: int = 15000  # Table IV
    save_interval: int = 500
    experiment_name: str = "hybridmimic"
    run_name: str = ""
    logger: str = "tensorboard"
    # Table I: the actor reads the noisy baseline history ("policy"); the critic its own group of
    # noise-free baseline + privileged frames, stacked the same way ("critic")
    obs_groups: dict = field(default_factory=lambda: {"actor": ["policy"], "critic": ["critic"]})
    check_for_nan: bool = True
    # TF32 tensor-core matmuls for the actor / critic (rollout inference and PPO update) on cuda;
    # the env keeps IEEE fp32. Ours, not rsl-rl's (HybridRunner reads it).
    tf32: bool = True
    algorithm: PpoCfg = field(default_factory=PpoCfg)
    actor: ActorCfg = field(default_factory=ActorCfg)
    critic: CriticCfg = field(default_factory=CriticCfg)
