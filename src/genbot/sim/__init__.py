"""Batched physics behind one interface: `cpu` (native MuJoCo, default) or `warp` (MuJoCo Warp)."""

from __future__ import annotations

import mujoco
import torch

from genbot.errors import GenbotError
from genbot.host import BACKENDS
from genbot.sim.base import PARAM_FIELDS, BatchedSim


def make_sim(model: mujoco.MjModel, num_envs: int, backend: str = "cpu", device: str | torch.device | None = None) -> BatchedSim:
    if backend == "cpu":
        from genbot.sim.cpu import CpuSim

        return CpuSim(model, num_envs)
    if backend == "warp":
        from genbot.sim.warp import WarpSim

        default = "cuda:0" if torch.cuda.is_available() else "cpu"
        return WarpSim(model, num_envs, device or default)
    raise GenbotError(f"--backend {backend}: expected one of {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "PARAM_FIELDS", "BatchedSim", "make_sim"]
