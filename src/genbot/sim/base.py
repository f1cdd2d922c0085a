"""The batched-simulation interface both physics backends implement.

A `BatchedSim` runs `num_envs` copies of one compiled MjModel. Everything the environment reads
or writes is a torch tensor of shape (num_envs, ...) on the backend's device: state (qpos, qvel,
ctrl) is writable in place, outputs (xpos, sensordata, actuator_force) are read-only views
refreshed by every call, and `param(name)` gives writable per-env copies of model fields for
domain randomisation. The environment never touches MuJoCo or Warp objects directly.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import mujoco
import torch

PARAM_FIELDS: tuple[str, ...] = (
    "actuator_gainprm",
    "actuator_biasprm",
    "body_mass",
    "body_inertia",
    "geom_friction",
    "geom_solref",
    "pair_friction",
    "pair_solref",
    "dof_frictionloss",
    "dof_armature",
    "opt.gravity",
)
"""Model fields the environment may randomise per env (MuJoCo names; `opt.` for options)."""

OUTPUT_FIELDS: tuple[str, ...] = ("xpos", "sensordata", "actuator_force")
"""Body positions, sensors (per-body contact forces), actuator forces: what the env reads."""


class BatchedSim(ABC):
    """`num_envs` simulations of `model`, exposed as torch tensors."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, device: str | torch.device) -> None:
        self.model = model
        self.num_envs = num_envs
        self.device = torch.device(device)
        self.qpos: torch.Tensor
        self.qvel: torch.Tensor
        self.ctrl: torch.Tensor
        self.outputs: dict[str, torch.Tensor] = {}

    def __getattr__(self, name: str) -> torch.Tensor:
        if name in OUTPUT_FIELDS and "outputs" in self.__dict__:
            return self.__dict__["outputs"][name]
        raise AttributeError(name)

    @abstractmethod
    def step(self, nstep: int) -> None:
        """Advance every env by `nstep` physics steps with the current ctrl; refresh outputs."""

    @abstractmethod
    def forward(self, env_ids: torch.Tensor | None = None) -> None:
        """Recompute derived quantities (kinematics, sensors) after writing qpos/qvel of `env_ids`."""

    @abstractmethod
    def param(self, name: str) -> torch.Tensor:
        """Writable per-env values of a model field in PARAM_FIELDS, shape (num_envs, ...)."""

    @abstractmethod
    def nonfinite(self) -> torch.Tensor:
        """Bool (num_envs,): envs whose state is not finite or whose simulation failed."""
