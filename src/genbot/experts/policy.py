"""Policies the evaluation, collection and playback code can run: anything with `act(env)`.

`ExpertPolicy` loads an rsl-rl actor from a GenBot expert checkpoint (which carries its own
network config) or from the actor file the zoo stores (`export_actor`: the actor's weights and its
observation normaliser in safetensors, the network config as JSON metadata; no optimiser state,
no pickle), and acts deterministically on the env's actor observations, with the action mean
clipped to +-10 (Table 3). The URMA student implements the same `act(env)`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Protocol

import torch

from genbot import spec
from genbot.envs import LocomotionEnv
from genbot.errors import GenbotError
from genbot.experts.run_config import config_file_near, run_env_config
from genbot.experts.train import LATEST, load_checkpoint
from genbot.generate.variants import is_id
from genbot.io import atomic_write_bytes, read_safetensors

ACTOR_FORMAT = "genbot-expert-actor/1"
"""The `format` key of an actor file's metadata; a file without it is not an expert actor."""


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


def read_actor_file(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """An actor file's tensors and metadata; one error line if it is not one (truncated, foreign)."""
    weights, meta = read_safetensors(path)
    if meta.get("format") != ACTOR_FORMAT:
        raise GenbotError(f"policy {path}: not a GenBot expert actor (metadata format {meta.get('format')!r}, expected {ACTOR_FORMAT})")
    return weights, meta


def export_actor(checkpoint: Path, out: Path, dtype: torch.dtype = torch.float16) -> dict[str, Any]:
    """Write a checkpoint's actor (weights and observation normaliser) as safetensors; give its metadata."""
    from safetensors.torch import save

    path = resolve_checkpoint(Path(checkpoint))
    state = load_checkpoint(path)
    infos = _expert_infos(state, path)
    weights = {k: (v.to(dtype) if v.is_floating_point() else v).contiguous() for k, v in state["actor_state_dict"].items()}
    meta = {"format": ACTOR_FORMAT, "robot": infos.get("robot"), "num_joints": int(infos["num_joints"]),
            "actor": infos["train_cfg"]["actor"], "iteration": int(state.get("iter", -1)) + 1, "dtype": str(dtype).removeprefix("torch.")}
    atomic_write_bytes(out, save(weights, metadata={"genbot": json.dumps(meta)}))
    return meta


def _expert_infos(state: Any, path: Path) -> dict[str, Any]:
    infos = state.get("infos") if isinstance(state, dict) else None
    if not isinstance(infos, dict) or "train_cfg" not in infos or "actor_state_dict" not in state:
        raise GenbotError(f"policy {path}: not a GenBot expert checkpoint (no train_cfg/actor weights)")
    return infos


def robot_near(robot: str | None, path: Path) -> str | None:
    """A checkpoint's robot: a GenBot id as it is; a robot file recorded relative to its run folder
    (what `train-expert` stores) resolved against that folder, from wherever the policy is loaded."""
    if not robot or is_id(robot) or Path(robot).is_absolute():
        return robot
    found = config_file_near(path)
    if found is not None and (found[0].parent / robot).exists():
        return str((found[0].parent / robot).resolve())
    return robot


class ExpertPolicy:
    """An expert from a training checkpoint (`.pt`, a run folder) or a zoo actor file (`.safetensors`)."""

    def __init__(self, path: Path, device: str = "cpu") -> None:
        from rsl_rl.models import MLPModel
        from tensordict import TensorDict

        path = Path(path)
        if path.suffix == ".safetensors":
            weights, meta = read_actor_file(path)
            num_joints, robot, actor_cfg = int(meta["num_joints"]), meta.get("robot"), dict(meta["actor"])
        else:
            path = resolve_checkpoint(path)
            state = load_checkpoint(path, device)
            infos = _expert_infos(state, path)
            num_joints, robot, actor_cfg = int(infos["num_joints"]), infos.get("robot"), dict(infos["train_cfg"]["actor"])
            weights = state["actor_state_dict"]
        self.name, self.num_joints, self.robot = str(path), num_joints, robot_near(robot, path)
        actor_cfg.pop("class_name", None)
        weights = {k: v.float() if v.is_floating_point() else v for k, v in weights.items()}
        first = next(v for k, v in weights.items() if k.startswith("mlp.") and k.endswith("weight"))
        self.num_obs = int(first.shape[1])
        dummy = TensorDict({"actor": torch.zeros(1, self.num_obs)}, batch_size=[1])
        self.model = MLPModel(dummy, {"actor": ["actor"]}, "actor", self.num_joints, **actor_cfg).to(device)
        try:
            self.model.load_state_dict(weights)
        except RuntimeError as e:
            raise GenbotError(f"policy {path}: weights do not fit the network its config describes ({str(e).splitlines()[0]})") from None
        self.model.eval()
        self.device = device
        self.env_config = run_env_config(path)
        """The MDP the expert was trained in (its run's config.json or zoo entry), None if unrecorded."""

    def act(self, env: LocomotionEnv) -> torch.Tensor:
        if env.num_actions != self.num_joints:
            raise GenbotError(f"policy {self.name}: trained for {self.num_joints} joints, robot has {env.num_actions}")
        with torch.inference_mode():
            obs = env.get_observations().to(self.device)
            return spec.clip_actions(self.model(obs))
