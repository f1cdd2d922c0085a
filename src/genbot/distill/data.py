"""Streaming demonstration loader: the paper's buffered slice loader (App. C.3), bounded in RAM.

A *slice* is a window of `slice_steps` steps x `slice_envs` envs of one robot's file (paper:
100 x 128). An epoch walks all training slices in random order through a buffer of at most
`buffer_slices` slices; each buffered slice's samples are drawn uniformly without replacement
until each has been seen `repeat` times. RAM is therefore set by the buffer, not the dataset.

Two batching modes:
- `per-robot` (the paper's): every mini-batch comes from one slice (one robot); consecutive
  mini-batches cycle through the buffer's slices, so an accumulation window of 8 mini-batches
  spans 8 slices, usually 8 robots.
- `mixed`: each batch draws from all buffered slices at once, and robots with different joint
  counts are padded and masked in the model (the paper's suggested "more principled solution").

Per robot, the last `val_steps` steps of its file are the validation split (paper: 100 of 600).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np
import torch

from genbot import spec
from genbot.data.demos import validate
from genbot.errors import GenbotError


@dataclass(frozen=True)
class RobotData:
    path: Path
    robot: str
    num_joints: int
    steps: int
    num_envs: int
    joint_descriptors: torch.Tensor  # [J, spec.DESCRIPTOR_DIM]
    general_constants: torch.Tensor  # [spec.GENERAL_CONSTANT_DIM]


@dataclass(frozen=True)
class Slice:
    robot: int  # index into the robot list
    step0: int
    steps: int
    env0: int
    envs: int


@dataclass
class Batch:
    """One mini-batch; d is shared [J, 18] (one robot) or per sample [B, J, 18] with a mask."""

    d: torch.Tensor
    joint_obs: torch.Tensor
    general_obs: torch.Tensor
    actions: torch.Tensor
    mask: torch.Tensor | None
    robot: int | None  # the single robot of a per-robot batch

    def __len__(self) -> int:
        return len(self.actions)

    def to(self, device) -> "Batch":
        move = lambda t: None if t is None else t.to(device, non_blocking=True)  # noqa: E731
        return Batch(move(self.d), move(self.joint_obs), move(self.general_obs), move(self.actions), move(self.mask), self.robot)


def open_robots(paths: list[Path]) -> list[RobotData]:
    robots = []
    for path in paths:
        validate(path)
        with h5py.File(path, "r") as f:
            robots.append(
                RobotData(
                    path=Path(path), robot=str(f.attrs["robot"]), num_joints=int(f.attrs["num_joints"]),
                    steps=int(f.attrs["steps"]), num_envs=int(f.attrs["num_envs"]),
                    joint_descriptors=torch.from_numpy(f["joint_descriptors"][()]),
                    general_constants=torch.from_numpy(f["general_constants"][()]),
                )
            )
    if not robots:
        raise GenbotError("no demonstration files selected")
    return robots


def val_steps_for(steps: int, val_steps: int) -> int:
    if steps < 2:
        raise GenbotError(f"a demonstration file needs at least 2 steps for a validation split, has {steps}")
    return min(val_steps, max(1, steps // 6))


def make_slices(
    robots: list[RobotData], split: str, slice_steps: int, slice_envs: int, val_steps: int, env_fraction: float = 1.0
) -> list[Slice]:
    """Slices tiling each robot's split; `env_fraction` keeps only the first share of its envs."""
    out = []
    for i, r in enumerate(robots):
        v = val_steps_for(r.steps, val_steps)
        lo, hi = (0, r.steps - v) if split == "train" else (r.steps - v, r.steps)
        envs = max(1, round(env_fraction * r.num_envs))
        for s in range(lo, hi, slice_steps):
            for e in range(0, envs, slice_envs):
                out.append(Slice(i, s, min(slice_steps, hi - s), e, min(slice_envs, envs - e)))
    return out


class SliceLoader:
    def __init__(
        self, robots: list[RobotData], slices: list[Slice], mode: str, batch_size: int, buffer_slices: int,
        repeat: int, seed: int = 0, shuffle: bool = True,
    ) -> None:
        if mode not in ("per-robot", "mixed"):
            raise GenbotError(f"--mode {mode}: expected per-robot or mixed")
        self.robots, self.slices, self.mode = robots, slices, mode
        self.batch_size, self.buffer_slices, self.repeat = batch_size, max(1, buffer_slices), max(1, repeat)
        self.seed, self.shuffle = seed, shuffle
        self.rng = np.random.default_rng(seed)
        self._files: dict[int, h5py.File] = {}

    def _read(self, s: Slice) -> dict[str, torch.Tensor]:
        f = self._files.get(s.robot)
        if f is None:
            f = self._files[s.robot] = h5py.File(self.robots[s.robot].path, "r")
        window = (slice(s.step0, s.step0 + s.steps), slice(s.env0, s.env0 + s.envs))
        r = self.robots[s.robot]
        joint = torch.from_numpy(np.asarray(f["joint_obs"][window], dtype=np.float32)).flatten(0, 1)
        general = torch.from_numpy(np.asarray(f["general_obs"][window], dtype=np.float32)).flatten(0, 1)
        actions = torch.from_numpy(np.asarray(f["actions"][window], dtype=np.float32)).flatten(0, 1)
        general = spec.general_obs(general, r.general_constants)
        return {"joint_obs": joint, "general_obs": general, "actions": actions}

    def num_batches(self) -> int:
        """Mini-batches per epoch (exact for per-robot, a close count for mixed)."""
        samples = [s.steps * s.envs * self.repeat for s in self.slices]
        if self.mode == "per-robot":
            return sum(-(-n // self.batch_size) for n in samples)
        return -(-sum(samples) // self.batch_size)

    def set_epoch(self, epoch: int) -> None:
        """Draw the next pass's order from (seed, epoch) alone, so that a run resumed at `epoch`
        reads the same batches as one that never stopped (as `DistributedSampler.set_epoch`)."""
        self.rng = np.random.default_rng((self.seed, epoch))

    def close(self) -> None:
        for f in self._files.values():
            f.close()
        self._files.clear()

    def __iter__(self) -> Iterator[Batch]:
        order = self.rng.permutation(len(self.slices)) if self.shuffle else np.arange(len(self.slices))
        for start in range(0, len(order), self.buffer_slices):
            group = [self.slices[i] for i in order[start : start + self.buffer_slices]]
            buffer = [self._read(s) for s in group]
            yield from (self._per_robot(group, buffer) if self.mode == "per-robot" else self._mixed(group, buffer))

    def _draws(self, n: int) -> np.ndarray:
        """Each of n samples `repeat` times, uniformly shuffled (sampling without replacement)."""
        idx = np.tile(np.arange(n), self.repeat)
        return self.rng.permutation(idx) if self.shuffle else idx

    def _per_robot(self, group: list[Slice], buffer: list[dict]) -> Iterator[Batch]:
        queues = []
        for s, data in zip(group, buffer):
            idx = self._draws(len(data["actions"]))
            queues.append([(s.robot, data, idx[i : i + self.batch_size]) for i in range(0, len(idx), self.batch_size)])
        # Round-robin over the buffered slices, so consecutive batches come from different slices.
        while any(queues):
            for q in queues:
                if q:
                    robot, data, idx = q.pop(0)
                    t = torch.from_numpy(idx)
                    yield Batch(self.robots[robot].joint_descriptors, data["joint_obs"][t], data["general_obs"][t],
                                data["actions"][t], None, robot)

    def _mixed(self, group: list[Slice], buffer: list[dict]) -> Iterator["MixedBatch"]:
        pairs = np.concatenate([np.stack([np.full(len(d["actions"]) * self.repeat, k), self._draws(len(d["actions"]))], 1)
                                for k, d in enumerate(buffer)])
        if self.shuffle:
            pairs = pairs[self.rng.permutation(len(pairs))]
        for start in range(0, len(pairs), self.batch_size):
            chunk = pairs[start : start + self.batch_size]
            by_robot: dict[int, list[tuple[int, np.ndarray]]] = {}
            for k in np.unique(chunk[:, 0]):
                by_robot.setdefault(group[k].robot, []).append((k, chunk[chunk[:, 0] == k, 1]))
            parts = []
            for robot, pieces in sorted(by_robot.items()):
                take = lambda key: torch.cat([buffer[k][key][torch.from_numpy(idx)] for k, idx in pieces])  # noqa: E731
                parts.append(Batch(self.robots[robot].joint_descriptors, take("joint_obs"), take("general_obs"), take("actions"), None, robot))
            yield MixedBatch(parts)


@dataclass
class MixedBatch:
    """A batch that mixes robots, held as one part per robot (`URMA.forward_segments`): descriptor
    work runs once per robot and nothing is padded, so it costs what a one-robot batch costs."""

    parts: list[Batch]

    def to(self, device) -> "MixedBatch":
        return MixedBatch([p.to(device) for p in self.parts])

    def __len__(self) -> int:
        return sum(len(p.actions) for p in self.parts)
