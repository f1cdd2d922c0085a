"""Where each stage of a study runs: the physics backend, the torch device, the executor (this
process, a local process pool or a Ray cluster) and what each task asks of it (issue 27).

A study has four stages (`STAGES`), each with its own `StageResources`: a plan sets them per stage
(`"resources": {"experts": {"backend": "warp", "gpus": 0.25}, "distill": {"gpus": 1}}`) and the
CLI's `--backend`, `--device`, `--executor`, `--address`, `--workers` and `--gpus-per-task` set them
for every stage at once, over the plan's. `Resources.check` runs before any work, so a GPU that is
not there, warp without CUDA or Ray that is not installed fails in a second, not an hour in.
Torch-free: the CLI builds and checks these before anything heavy is imported.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from genbot.config import from_dict
from genbot.errors import GenbotError
from genbot.host import BACKENDS, check_device

STAGES = ("experts", "collect", "distill", "evaluate")
EXECUTORS = ("local", "ray")


@dataclass(frozen=True)
class StageResources:
    backend: str | None = None
    """Physics backend of the stages that step envs; None: the expert preset's (distillation steps none)."""
    device: str | None = None
    """cpu or cuda[:N]; None: cuda:0 where the stage asks for GPUs or runs warp, else cpu. Under Ray a
    task sees only the GPUs Ray gave it, so its device is `cuda` (index 0 of those)."""
    executor: str = "local"
    address: str | None = None
    """Ray: an existing cluster (`ray.init(address=...)`); None starts Ray on this machine."""
    workers: int = 1
    """Local executor: tasks in parallel (1: one after another in this process)."""
    gpus: float = 0.0
    """Ray: the GPU fraction each task asks for (0.25: four 4,096-env experts share one GPU)."""
    cpus: float = 1.0
    """Ray: the CPUs each task asks for."""
    retries: int = 2
    """Ray: how often a task whose worker died (a lost node, a kill) is run again; it resumes from its
    last checkpoint, and what finished is never redone."""
    nproc: int = 1
    """Distillation: processes per student, as one DDP job under torchrun (gloo on CPUs, nccl on
    GPUs); under Ray the task asks for `gpus` and `cpus` for all of them."""

    def resolved(self, default_backend: str = "cpu") -> StageResources:
        """Backend and device filled in: the backend from `default_backend`, the device from the backend
        and the GPU request."""
        backend = self.backend or default_backend
        device = self.device or ("cuda:0" if backend == "warp" or self.gpus > 0 else "cpu")
        if self.executor == "ray" and device.startswith("cuda"):
            device = "cuda:0"
        return replace(self, backend=backend, device=device)

    def check(self, where: str = "", steps_envs: bool = True, default_backend: str = "cpu") -> None:
        """One error line, prefixed with `where` (a plan's stage key; empty for a command's own
        options), for a request this machine or Ray cannot serve; a Ray cluster's GPUs are counted
        when it starts (`tasks.ray_session`)."""
        try:
            self._check(steps_envs, default_backend)
        except GenbotError as e:
            raise GenbotError(f"{where}: {e}" if where else str(e)) from None

    def _check(self, steps_envs: bool, default_backend: str) -> None:
        r = self.resolved(default_backend)
        if r.executor not in EXECUTORS:
            raise GenbotError(f"--executor {r.executor}: expected one of {', '.join(EXECUTORS)}")
        if r.backend not in BACKENDS:
            raise GenbotError(f"--backend {r.backend}: expected one of {', '.join(BACKENDS)}")
        backend = r.backend if steps_envs else None
        if r.executor == "local":
            check_device(backend, r.device)
            return
        try:
            import ray  # noqa: F401
        except ImportError:
            raise GenbotError("--executor ray: Ray is not installed (pip install 'ray')") from None
        if self.device not in (None, "cpu", "cuda", "cuda:0"):
            raise GenbotError(f"--device {self.device}: under Ray a task sees only the GPUs Ray gave it; use cuda")
        if r.device != "cpu" and r.gpus <= 0:
            raise GenbotError(f"--device {r.device} under Ray needs --gpus-per-task > 0 (the GPU fraction each task asks for)")
        if backend == "cpu" and r.device != "cpu":
            raise GenbotError(f"--device {r.device}: the cpu backend (mujoco.batch) runs on the CPU; use --backend warp")
        if r.address is None and r.gpus > 0:  # Ray would start here: this machine's GPUs are all it gets
            import torch

            if torch.cuda.device_count() < r.gpus:
                raise GenbotError(f"--gpus-per-task {r.gpus:g}: this machine has {torch.cuda.device_count()} CUDA device(s); "
                                  "give --address of a Ray cluster with GPUs")


@dataclass(frozen=True)
class Resources:
    experts: StageResources = StageResources()
    collect: StageResources = StageResources()
    distill: StageResources = StageResources()
    evaluate: StageResources = StageResources()

    @classmethod
    def from_dict(cls, data: Any, where: str) -> Resources:
        """From a plan's `resources` object, each stage's fields typed (`genbot.config.from_dict`) and
        in range, with one error line naming the key."""
        if not isinstance(data, dict):
            raise GenbotError(f"{where}: expected an object with keys among {', '.join(STAGES)}")
        res = from_dict(cls, data, where)
        for stage in STAGES:
            r = getattr(res, stage)
            if r.workers < 1 or r.nproc < 1 or r.retries < 0 or r.gpus < 0 or r.cpus <= 0:
                raise GenbotError(f"{where}.{stage}: workers >= 1, nproc >= 1, retries >= 0, gpus >= 0 and cpus > 0 expected")
        return res

    def override(self, **cli: Any) -> Resources:
        """Every stage with the CLI's non-None values (`backend=`, `device=`, `executor=`, ...) over the plan's."""
        given = {k: v for k, v in cli.items() if v is not None}
        if not given:
            return self
        return Resources(**{s: replace(getattr(self, s), **given) for s in STAGES})

    def check(self, default_backend: str = "cpu", where: str = "resources") -> None:
        for stage in STAGES:
            getattr(self, stage).check(f"{where}.{stage}", stage != "distill", default_backend)

    def ray_stage(self) -> StageResources | None:
        """The first stage that runs on Ray (its address is the cluster's), or None."""
        return next((getattr(self, s) for s in STAGES if getattr(self, s).executor == "ray"), None)
