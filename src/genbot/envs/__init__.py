"""The locomotion MDP (paper App. A): scene, reward terms, randomisation, curriculum, VecEnv."""

from genbot.envs.config import EnvConfig, RandomizationConfig
from genbot.envs.locomotion import LocomotionEnv

__all__ = ["EnvConfig", "LocomotionEnv", "RandomizationConfig"]
