"""`warp` backend: MuJoCo Warp on a GPU (or on Warp's CPU device, for smoke tests).

Every randomisable field is batched per world at construction (`put_model(batch_sizes=...)`),
`nconmax`/`njmax` are set explicitly per world, and on CUDA the decimated step (nstep physics
steps) is captured once as a CUDA graph and replayed. Tensors are zero-copy `wp.to_torch` views.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from genbot.sim.base import OUTPUT_FIELDS, PARAM_FIELDS, BatchedSim


def contact_capacity(model: mujoco.MjModel) -> tuple[int, int]:
    """Per-world contact and constraint capacity: room for every robot geom touching the floor
    a few times, plus self-contacts; a pyramidal condim-3 contact takes 4 rows (6 leaves headroom)."""
    nconmax = max(32, 4 * int(model.ngeom))
    return nconmax, 6 * nconmax + 2 * int(model.nv)


class WarpSim(BatchedSim):
    def __init__(self, model: mujoco.MjModel, num_envs: int, device: str | torch.device = "cuda:0") -> None:
        import warp as wp

        wp.config.quiet = True  # no per-kernel compile/load lines
        import mujoco_warp as mjw

        super().__init__(model, num_envs, device)
        self._wp, self._mjw = wp, mjw
        wp.init()
        self._wp_device = "cpu" if self.device.type == "cpu" else f"cuda:{self.device.index or 0}"
        nconmax, njmax = contact_capacity(model)
        with wp.ScopedDevice(self._wp_device):
            fields = [f for f in PARAM_FIELDS if not f.startswith("opt.")]
            self.m = mjw.put_model(model, batch_sizes={f: num_envs for f in fields})
            # The solver or its line search meeting their iteration limits now and then is normal
            # and silent in C MuJoCo; mujoco-warp prints two lines each time, burying every log.
            self.m.opt.warn_overflow &= ~(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS)
            # Option fields are not in put_model's batch_sizes; kernels index them modulo their
            # leading size, so a tiled copy makes them per world too.
            for name in (f[4:] for f in PARAM_FIELDS if f.startswith("opt.")):
                shared = getattr(self.m.opt, name)
                tiled = np.repeat(shared.numpy()[:1], num_envs, axis=0)
                setattr(self.m.opt, name, wp.array(tiled, dtype=shared.dtype))
            data = mujoco.MjData(model)
            if model.nkey:
                mujoco.mj_resetDataKeyframe(model, data, 0)
            mujoco.mj_forward(model, data)
            self.d = mjw.put_data(model, data, nworld=num_envs, nconmax=nconmax, njmax=njmax)
        self.qpos = wp.to_torch(self.d.qpos)
        self.qvel = wp.to_torch(self.d.qvel)
        self.ctrl = wp.to_torch(self.d.ctrl)
        self.outputs = {name: wp.to_torch(getattr(self.d, name)) for name in OUTPUT_FIELDS}
        self._graphs: dict[int, object] = {}

    def _field(self, name: str):
        return getattr(self.m.opt, name[4:]) if name.startswith("opt.") else getattr(self.m, name)

    def step(self, nstep: int) -> None:
        wp, mjw = self._wp, self._mjw
        with wp.ScopedDevice(self._wp_device):
            if self._wp_device == "cpu" or not wp.is_mempool_enabled(self._wp_device):
                for _ in range(nstep):
                    mjw.step(self.m, self.d)
                return
            graph = self._graphs.get(nstep)
            if graph is None:
                with wp.ScopedCapture() as capture:
                    for _ in range(nstep):
                        mjw.step(self.m, self.d)
                graph = self._graphs[nstep] = capture.graph
            wp.capture_launch(graph)

    def forward(self, env_ids: torch.Tensor | None = None) -> None:  # all worlds: cheap on a GPU
        with self._wp.ScopedDevice(self._wp_device):
            self._mjw.forward(self.m, self.d)

    def param(self, name: str) -> torch.Tensor:
        if name not in PARAM_FIELDS:
            raise KeyError(f"{name} is not a randomisable field ({', '.join(PARAM_FIELDS)})")
        return self._wp.to_torch(self._field(name))

    def nonfinite(self) -> torch.Tensor:
        return ~(torch.isfinite(self.qpos).all(1) & torch.isfinite(self.qvel).all(1))
