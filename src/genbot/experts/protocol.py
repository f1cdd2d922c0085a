"""The paper's evaluation protocol as a named config (torch-free: the CLI reads its defaults)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from genbot.envs.config import EnvConfig


@dataclass(frozen=True)
class EvalProtocol:
    """The paper's protocol as a config applied on top of a run's env config: every env at
    curriculum `curriculum` (full randomisation of the run's ranges, noise, pushes), the paper's
    reward as the common metric whatever reward the run trained with, fixed envs and seed."""

    curriculum: float = 1.0
    reward_preset: str = "paper"
    num_envs: int = 256
    seed: int = 1
    max_steps: int = 1000
    """Episode length (the paper: 1000 control steps, 20 s); shorter only in quick plans and tests."""

    def apply(self, env: EnvConfig, backend: str | None = None, device: str | None = None) -> EnvConfig:
        return replace(env, fixed_curriculum=self.curriculum, reward_preset=self.reward_preset, reward_overrides={},
                       full_weight_penalties=(), num_envs=self.num_envs, seed=self.seed, episode_length=self.max_steps,
                       backend=backend or env.backend, device=device or env.device)

    def record(self) -> dict[str, Any]:
        """The protocol as a stored evaluation names it (zoo entries, study reports): what a later
        reader compares before trusting a stored return."""
        return {"curriculum": self.curriculum, "max_steps": self.max_steps, "envs": self.num_envs, "seed": self.seed,
                "return": "until the first fall"}
