"""What the env's term modules (state, commands, events, terminations, curriculum, observations)
see of the env: `LocomotionEnv` satisfies this protocol, and the term modules import it instead
of the env, so the env imports its parts and no part imports the env."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import torch

if TYPE_CHECKING:
    from genbot.envs.config import EnvConfig
    from genbot.envs.randomization import DomainRandomization
    from genbot.envs.scene import Scene
    from genbot.sim.base import BatchedSim


class EnvView(Protocol):
    cfg: EnvConfig
    device: torch.device
    num_envs: int
    robot_class: str
    sim: BatchedSim
    scene: Scene
    dr: DomainRandomization
    down: torch.Tensor
    """World gravity direction, [N, 3]."""
    curriculum: torch.Tensor
    commands: torch.Tensor
    actions: torch.Tensor
    air_time: torch.Tensor
    episode_length_buf: torch.Tensor
    episode_steps: torch.Tensor
    max_episode_length: int
    tracking_error_sum: torch.Tensor
    urma_joint_obs: torch.Tensor
    urma_general_obs: torch.Tensor

    @property
    def state(self) -> dict[str, torch.Tensor]: ...

    def rand(self, *shape: int) -> torch.Tensor: ...

    def uniform(self, *shape: int) -> torch.Tensor: ...
