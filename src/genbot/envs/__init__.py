"""The locomotion MDP (paper App. A): scene, reward terms, randomisation, curriculum, VecEnv.

`LocomotionEnv` (torch) loads on first use, so `genbot.envs.config` stays light for the CLI."""

from typing import Any

from genbot.envs.config import EnvConfig, RandomizationConfig

__all__ = ["EnvConfig", "LocomotionEnv", "RandomizationConfig"]


def __getattr__(name: str) -> Any:
    if name == "LocomotionEnv":
        from genbot.envs.locomotion import LocomotionEnv

        return LocomotionEnv
    raise AttributeError(f"module 'genbot.envs' has no attribute {name!r}")
