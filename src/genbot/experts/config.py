"""PPO presets for per-robot experts: `paper` (Table 3 exactly), `cpu` (a 2-core machine) and `gpu`.

`cpu` keeps every PPO hyper-parameter of Table 3 and changes only what a 2-core machine forces:
512 envs instead of 4096 (4 mini-batches of 3,072), a few thousand iterations instead of 17,500,
empirical observation normalisation, and a curriculum step that keeps the paper's pace relative
to the run (`paced_curriculum_step`: each env ends at most iterations x 24 / 1000 episodes, so
0.01 x 17,500 / 2,500 = 0.07 lets it climb the same 4.2 units of c). It also holds T15 at full
weight (docs/decisions/t15-full-weight.md) and runs the PPO update, and the rollout's network
passes with it, in bf16 where the CPU computes bf16 natively (docs/decisions/bf16-rollout.md).
Env states, advantages, parameters and optimiser state stay float32 either way.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

from genbot.errors import GenbotError
from genbot.host import native_bf16


@dataclass(frozen=True)
class ExpertConfig:
    preset: str = "custom"
    """The preset this config started from (`expert_config` sets it); its own fields say what was changed."""
    num_envs: int = 4096
    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    learning_rate: float = 1e-3
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    entropy_coef: float = 0.002
    gamma: float = 0.99
    lam: float = 0.95
    clip_param: float = 0.2
    max_grad_norm: float = 1.0
    value_loss_coef: float = 1.0
    init_std: float = 1.0
    hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    obs_normalization: bool = False
    iterations: dict[str, int] = field(default_factory=lambda: {"quadruped": 17500, "hexapod": 17500, "humanoid": 42500})
    save_interval: int = 1000
    curriculum_step: float = 0.01
    full_weight_penalties: tuple[str, ...] = ()
    """Penalties the curriculum does not scale (EnvConfig.full_weight_penalties); the paper: none,
    the `cpu` preset: T15."""
    critic_randomization: bool = False
    """The critic also observes the domain-randomisation draws (EnvConfig.critic_randomization)."""
    seed: int = 42
    random_initial_episode_length: bool = True
    """Stagger the envs' time-out clocks each time training starts or resumes (the released
    training's `init_at_random_ep_len=True`; the paper is silent). Evaluation never staggers."""
    orthogonal_init: bool = True
    """The released networks' initialisation (`train.orthogonal_init`; the paper is silent);
    False keeps rsl-rl-lib's default PyTorch initialisation."""
    backend: str = "cpu"
    """The physics backend the preset is sized for (`cpu`: mujoco.batch; `warp`: MuJoCo Warp on a
    GPU, its decimated step captured as a CUDA graph); `--backend` overrides it."""
    mixed_precision: bool | None = False
    """bfloat16 autocast in the PPO update (rsl-rl's `use_mixed_precision`) and in the rollout's
    network passes, so both see the same policy (`train.rollout_precision`); None = where native."""

    def iterations_for(self, robot_class: str) -> int:
        return self.iterations[robot_class]

    def uses_mixed_precision(self, device: str) -> bool:
        if self.mixed_precision is not None:
            return self.mixed_precision
        return native_bf16(device)

    def rsl_rl(self, device: str = "cpu") -> dict[str, Any]:
        """The train_cfg dict rsl-rl-lib 5.5.1's OnPolicyRunner/PPO expect."""
        return {
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": self.save_interval,
            "obs_groups": {"actor": ["actor"], "critic": ["critic"]},
            "algorithm": {
                "class_name": "PPO",
                "num_learning_epochs": self.num_learning_epochs,
                "num_mini_batches": self.num_mini_batches,
                "learning_rate": self.learning_rate,
                "schedule": self.schedule,
                "desired_kl": self.desired_kl,
                "entropy_coef": self.entropy_coef,
                "gamma": self.gamma,
                "lam": self.lam,
                "clip_param": self.clip_param,
                "max_grad_norm": self.max_grad_norm,
                "value_loss_coef": self.value_loss_coef,
                "use_clipped_value_loss": True,
                "use_mixed_precision": self.uses_mixed_precision(device),
            },
            "actor": {
                "class_name": "MLPModel",
                "hidden_dims": list(self.hidden_dims),
                "activation": self.activation,
                "obs_normalization": self.obs_normalization,
                "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.init_std},
            },
            "critic": {
                "class_name": "MLPModel",
                "hidden_dims": list(self.hidden_dims),
                "activation": self.activation,
                "obs_normalization": self.obs_normalization,
            },
        }

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def paced_curriculum_step(iterations: int, paper: ExpertConfig = ExpertConfig(), robot_class: str = "quadruped") -> float:
    """The curriculum step that lets an env climb as many units of c in `iterations` as the paper's
    step does in its run (episodes per env scale with iterations): 0.07 for 2,500 iterations."""
    return round(paper.curriculum_step * paper.iterations_for(robot_class) / iterations, 4)


_CPU_ITERATIONS = {"quadruped": 2500, "hexapod": 2500, "humanoid": 4000}

PRESETS: dict[str, ExpertConfig] = {
    "paper": ExpertConfig(preset="paper"),
    "cpu": ExpertConfig(
        preset="cpu",
        num_envs=512,
        obs_normalization=True,
        iterations=_CPU_ITERATIONS,
        save_interval=100,
        curriculum_step=paced_curriculum_step(_CPU_ITERATIONS["quadruped"]),
        full_weight_penalties=("T15_symmetry",),
        mixed_precision=None,
    ),
    "gpu": ExpertConfig(preset="gpu", backend="warp", save_interval=500, mixed_precision=None),
}
"""`gpu` is Table 3 exactly (4,096 envs, the paper's iterations and curriculum) on MuJoCo Warp with
bf16 autocast in the PPO update where the GPU computes it natively; it is unmeasured on a GPU so
far (`benchmarks/gpu_check.sh` measures it when one is lent)."""


ENV_FIELDS_OWNED = ("num_envs", "seed", "curriculum_step", "full_weight_penalties", "critic_randomization")
"""EnvConfig fields an expert run takes from its ExpertConfig (the preset couples them to PPO's
batch and pace): `--set expert.FIELD`, never `--set env.FIELD`."""


PRECISIONS: dict[str, bool | None] = {"auto": None, "bf16": True, "fp32": False}
"""`--precision` names for ExpertConfig.mixed_precision."""


def expert_config(preset: str, **overrides: Any) -> ExpertConfig:
    if preset not in PRESETS:
        raise GenbotError(f"--preset {preset}: expected one of {', '.join(PRESETS)}")
    known = {k: v for k, v in overrides.items() if v is not None}
    return replace(PRESETS[preset], **known)
