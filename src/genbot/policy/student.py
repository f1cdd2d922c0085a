"""A distilled URMA as a `Policy` (act on any robot from its descriptors), and policy loading."""

from __future__ import annotations

from pathlib import Path

import torch

from genbot.errors import GenbotError
from genbot.policy.urma import URMA, URMAConfig


def urma_from_checkpoint(path: Path, device: str = "cpu") -> tuple[URMA, dict]:
    try:
        state = torch.load(path, map_location=device, weights_only=False)
    except Exception as e:
        raise GenbotError(f"policy {path}: not a readable checkpoint ({e})") from None
    if "model_config" not in state or "model" not in state:
        raise GenbotError(f"policy {path}: not a GenBot URMA checkpoint")
    config = dict(state["model_config"])
    config["core_dims"] = tuple(config["core_dims"])
    model = URMA(URMAConfig(**config)).to(device)
    model.load_state_dict(state["model"])
    model.eval()
    return model, state


class URMAPolicy:
    def __init__(self, path: Path, device: str = "cpu") -> None:
        path = Path(path)
        if path.is_dir():
            path = path / "best.pt"
        self.model, self.state = urma_from_checkpoint(path, device)
        self.name, self.device = str(path), device

    def act(self, env) -> torch.Tensor:
        u = env.urma_observations()
        general = torch.cat([u["general_obs"], u["general_constants"].expand(env.num_envs, -1)], 1)
        with torch.inference_mode():
            return self.model(u["joint_descriptors"].to(self.device), u["joint_obs"].to(self.device), general.to(self.device))


def load_policy(path: Path, device: str = "cpu"):
    """An expert checkpoint/run folder or a URMA checkpoint/run folder, as a Policy."""
    from genbot.experts.policy import ExpertPolicy

    path = Path(path)
    if path.is_dir():
        if (path / "best.pt").is_file():
            return URMAPolicy(path / "best.pt", device)
        return ExpertPolicy(path, device)
    if not path.is_file():
        raise GenbotError(f"policy {path}: not found")
    keys = torch.load(path, map_location="cpu", weights_only=False)
    if isinstance(keys, dict) and "model_config" in keys:
        return URMAPolicy(path, device)
    return ExpertPolicy(path, device)
