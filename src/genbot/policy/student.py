"""A distilled URMA as a `Policy` (act on any robot from its descriptors), and policy loading.

A student comes from a distillation checkpoint (`best.pt`, loaded with `weights_only=True`: no code
runs from it) or from the file the zoo stores (`export_urma`: the weights in safetensors, the model
config and the training robots as JSON metadata).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from genbot import spec
from genbot.errors import GenbotError
from genbot.experts.policy import ACTOR_FORMAT, ExpertPolicy
from genbot.io import atomic_write_bytes, read_safetensors, read_torch
from genbot.policy.urma import URMA
from genbot.policy.config import BEST_CHECKPOINT, URMAConfig

URMA_FORMAT = "genbot-urma/1"
"""The `format` key of a student file's metadata."""


def read_checkpoint(path: Path, device: str = "cpu") -> dict[str, Any]:
    """A torch checkpoint as plain tensors and containers; a pickle that would run code is refused."""
    state = read_torch(path, "policy", device)
    if not isinstance(state, dict):
        raise GenbotError(f"policy {path}: not a GenBot checkpoint (holds a {type(state).__name__})")
    return state


def _model(config: dict[str, Any], weights: dict[str, torch.Tensor], path: Path, device: str) -> URMA:
    try:
        config = dict(config)
        config["core_dims"] = tuple(config["core_dims"])
        model = URMA(URMAConfig(**config)).to(device)
        model.load_state_dict({k: v.float() for k, v in weights.items()})
    except (TypeError, KeyError, RuntimeError) as e:
        raise GenbotError(f"policy {path}: weights do not fit a URMA ({str(e).splitlines()[0][:200]})") from None
    model.eval()
    return model


def urma_from_checkpoint(path: Path, device: str = "cpu") -> tuple[URMA, dict]:
    if Path(path).suffix == ".safetensors":
        weights, meta = read_safetensors(path)
        if meta.get("format") != URMA_FORMAT:
            raise GenbotError(f"policy {path}: not a GenBot URMA file (metadata format {meta.get('format')!r}, expected {URMA_FORMAT})")
        return _model(meta["model_config"], weights, path, device), meta
    state = read_checkpoint(path, device)
    if "model_config" not in state or "model" not in state:
        raise GenbotError(f"policy {path}: not a GenBot URMA checkpoint")
    return _model(state["model_config"], state["model"], path, device), state


def export_urma(checkpoint: Path, out: Path, dtype: torch.dtype = torch.float16) -> dict[str, Any]:
    """Write a distillation checkpoint's student as safetensors; give its metadata."""
    from safetensors.torch import save

    state = read_checkpoint(checkpoint)
    if "model_config" not in state or "model" not in state:
        raise GenbotError(f"policy {checkpoint}: not a GenBot URMA checkpoint")
    meta = {"format": URMA_FORMAT, "model_config": state["model_config"], "robots": list(state.get("robots", [])),
            "epoch": state.get("epoch"), "val_loss": state.get("val_loss"), "dtype": str(dtype).removeprefix("torch.")}
    weights = {k: v.to(dtype).contiguous() for k, v in state["model"].items()}
    atomic_write_bytes(out, save(weights, metadata={"genbot": json.dumps(meta)}))
    return meta


class URMAPolicy:
    def __init__(self, path: Path, device: str = "cpu") -> None:
        path = Path(path)
        if path.is_dir():
            path = path / BEST_CHECKPOINT
        self.model, self.state = urma_from_checkpoint(path, device)
        self.name, self.device = str(path), device

    def act(self, env) -> torch.Tensor:
        u = env.urma_observations()
        general = spec.general_obs(u["general_obs"], u["general_constants"])
        with torch.inference_mode():
            return self.model(u["joint_descriptors"].to(self.device), u["joint_obs"].to(self.device), general.to(self.device))


def load_policy(path: Path, device: str = "cpu"):
    """An expert checkpoint/run folder/actor file or a URMA checkpoint/run folder/file, as a Policy."""
    path = Path(path)
    if path.is_dir():
        if (path / BEST_CHECKPOINT).is_file():
            return URMAPolicy(path / BEST_CHECKPOINT, device)
        return ExpertPolicy(path, device)
    if not path.is_file():
        raise GenbotError(f"policy {path}: not found")
    if path.suffix == ".safetensors":
        fmt = read_safetensors(path, with_tensors=False)[1].get("format")
        if fmt == URMA_FORMAT:
            return URMAPolicy(path, device)
        if fmt == ACTOR_FORMAT:
            return ExpertPolicy(path, device)
        raise GenbotError(f"policy {path}: not a GenBot policy file (metadata format {fmt!r})")
    if "model_config" in read_checkpoint(path):
        return URMAPolicy(path, device)
    return ExpertPolicy(path, device)
