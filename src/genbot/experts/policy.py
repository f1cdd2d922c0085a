"""Policies the evaluation, collection and playback code can run: anything with `act(env)`.

`ExpertPolicy` loads an rsl-rl actor from a GenBot expert checkpoint (which carries its own
network config) and acts deterministically on the env's actor observations, with the action
mean clipped to +-10 (Table 3). The URMA student will implement the same `act(env)`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import torch

from genbot.envs import LocomotionEnv
from genbot.errors import GenbotError
from genbot.experts.train import LATEST, load_checkpoint

ACTION_MEAN_CLIP = 10.0


class Policy(Protocol):
    name: str

    def act(self, env: LocomotionEnv) -> torch.Tensor: ...


class NominalPosePolicy:
    """Always action 0, i.e. joint targets at the nominal pose: the do-nothing baseline a trained
    policy is measured against."""

    name = "nominal pose"

    def act(self, env: LocomotionEnv) -> torch.Tensor:
        return torch.zeros(env.num_envs, env.num_actions, device=env.device)


def resolve_checkpoint(path: Path) -> Path:
    """A run folder means its latest checkpoint."""
    if path.is_dir():
        path = path / LATEST
    if not path.is_file():
        raise GenbotError(f"policy {path}: no such checkpoint (expected a .pt file or an expert run folder)")
    return path


class ExpertPolicy:
    def __init__(self, path: Path, device: str = "cpu") -> None:
        from rsl_rl.models import MLPModel
        from tensordict import TensorDict

        path = resolve_checkpoint(Path(path))
        state = load_checkpoint(path, device)
        infos = state.get("infos") or {}
        if "train_cfg" not in infos or "actor_state_dict" not in state:
            raise GenbotError(f"policy {path}: not a GenBot expert checkpoint (no train_cfg/actor weights)")
        self.name = str(path)
        self.num_joints = int(infos["num_joints"])
        self.robot = infos.get("robot")
        actor_cfg = dict(infos["train_cfg"]["actor"])
        actor_cfg.pop("class_name")
        weights = state["actor_state_dict"]
        first = next(v for k, v in weights.items() if k.endswith("weight"))
        dummy = TensorDict({"actor": torch.zeros(1, first.shape[1])}, batch_size=[1])
        self.model = MLPModel(dummy, {"actor": ["actor"]}, "actor", self.num_joints, **actor_cfg).to(device)
        self.model.load_state_dict(weights)
        self.model.eval()
        self.device = device

    def act(self, env: LocomotionEnv) -> torch.Tensor:
        if env.num_actions != self.num_joints:
            raise GenbotError(f"policy {self.name}: trained for {self.num_joints} joints, robot has {env.num_actions}")
        with torch.inference_mode():
            obs = env.get_observations().to(self.device)
            return self.model(obs).clamp(-ACTION_MEAN_CLIP, ACTION_MEAN_CLIP)
