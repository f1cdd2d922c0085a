"""Distillation schedules, offline (behaviour cloning) and online (DAgger); torch-free, so the CLI
reads their defaults."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from genbot.policy.config import URMAConfig


@dataclass(frozen=True)
class DistillConfig:
    mode: str = "per-robot"
    epochs: int = 80
    batch_size: int = 64  # per-robot mini-batch; mixed batches are batch_size * accumulation
    accumulation: int = 8
    learning_rate: float = 3e-4
    weight_decay: float = 0.0
    betas: tuple[float, float] = (0.9, 0.999)
    grad_clip: float = 5.0
    slice_steps: int = 100
    slice_envs: int = 128
    buffer_slices: int = 1024
    repeat: int = 3
    val_steps: int = 100
    env_fraction: float = 1.0  # use only this share of each robot's trajectories (pure data scaling, C8)
    description_noise: float = 0.0
    """Relative sd of a multiplicative Gaussian perturbation of each training robot's description
    (its joint descriptors and general constants), drawn afresh for every robot in every batch
    (`objective.perturb_description`): the student then sees a neighbourhood of each training
    morphology instead of one point, and is pushed to change its actions smoothly between them.
    0: the paper's cloning, descriptions as they are."""
    seed: int = 0
    model: URMAConfig = field(default_factory=URMAConfig)

    def loader_batch(self) -> int:
        return self.batch_size if self.mode == "per-robot" else self.batch_size * self.accumulation

    def steps_per_update(self) -> int:
        return self.accumulation if self.mode == "per-robot" else 1


@dataclass(frozen=True)
class DaggerConfig:
    rounds: int = 30
    num_envs: int = 256
    steps_per_round: int = 50
    beta_rounds: int = 4
    """Rounds over which the expert's share of the driving falls from 1 to 0."""
    buffer_per_robot: int = 300_000
    passes: float = 4.0
    """Gradient samples per round, as a multiple of the samples the round added."""
    batch_size: int = 512
    accumulation: int = 4
    learning_rate: float = 1e-3
    min_learning_rate: float = 1e-5
    weight_decay: float = 0.0
    grad_clip: float = 5.0
    eval_every: int = 5
    """Rounds between validation evaluations (the paper protocol on every training robot); 0 = only at the end."""
    eval_envs: int = 64
    seed: int = 0
    model: URMAConfig = field(default_factory=URMAConfig)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
