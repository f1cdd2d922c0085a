"""`cpu` backend: native MuJoCo (C, multi-threaded, deterministic) through `mujoco.batch`.

State and parameter tensors are zero-copy torch views of the batch's live numpy arrays
(float64), so the environment's in-place writes reach the simulation without copies.
"""

from __future__ import annotations

import os

import mujoco
import mujoco.batch
import numpy as np
import torch

from genbot.sim.base import OUTPUT_FIELDS, PARAM_FIELDS, BatchedSim


def _view(array: np.ndarray) -> torch.Tensor:
    if not array.flags.writeable:  # outputs are refreshed in place; torch only reads them
        array = array.view()
        array.flags.writeable = True
    return torch.from_numpy(array)


class CpuSim(BatchedSim):
    def __init__(self, model: mujoco.MjModel, num_envs: int) -> None:
        super().__init__(model, num_envs, "cpu")
        threads = int(os.environ.get("GENBOT_SIM_THREADS", os.cpu_count() or 1))  # a side-by-side run sets 1
        self.batch = mujoco.batch.Batch(model, num_envs, nthread=max(1, threads))
        self.batch.reset(keyframe=0 if model.nkey else -1)
        self.qpos = torch.from_numpy(self.batch.bind("qpos"))
        self.qvel = torch.from_numpy(self.batch.bind("qvel"))
        self.ctrl = torch.from_numpy(self.batch.bind("ctrl"))
        self.outputs = {name: _view(self.batch.bind(name)) for name in OUTPUT_FIELDS}
        self._params: dict[str, torch.Tensor] = {}
        self._time = self.batch.bind("time")
        self._restarted = np.zeros(num_envs, dtype=bool)

    def step(self, nstep: int) -> None:
        before = self._time.copy()
        self.batch.step(nstep=nstep)
        # MuJoCo resets an unstable simulation to qpos0 by itself (time restarts at 0): catch it.
        self._restarted = self._time < before + 0.5 * nstep * self.model.opt.timestep

    def forward(self, env_ids: torch.Tensor | None = None) -> None:
        self.batch.forward(None if env_ids is None else env_ids.cpu().numpy())

    def param(self, name: str) -> torch.Tensor:
        if name not in PARAM_FIELDS:
            raise KeyError(f"{name} is not a randomisable field ({', '.join(PARAM_FIELDS)})")
        if name not in self._params:
            self._params[name] = torch.from_numpy(self.batch.expand(name))
        return self._params[name]

    def nonfinite(self) -> torch.Tensor:
        qpos, qvel = self.qpos.numpy(), self.qvel.numpy()  # numpy: a tenth of torch's per-op cost here
        return torch.from_numpy(~(np.isfinite(qpos).all(1) & np.isfinite(qvel).all(1)) | self._restarted)
