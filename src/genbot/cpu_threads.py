"""Torch's CPU threads where the work is many small ops: one thread, not a pool to wake.

The package sets OMP_WAIT_POLICY=PASSIVE on import (`genbot/__init__.py`: a pool that spins stalls
beside a busy process, benchmarks/contention.py), so every op that goes parallel wakes a sleeping
thread first. On a VM that wake costs more than a small op itself:
- the env's step (a few hundred ops on [num_envs, ~20] tensors): `read_state` took 3.7-5.2 ms on
  two threads and 1.9 ms on one (quadruped/8, 512 envs);
- distillation (thousands of ops per update on [512, ~64] tensors): the `cpu` URMA trained at
  6.5-7.2k samples/s on two threads and 14.5-17.8k on one, the paper-size URMA at 5.0k and 7.3k; beside
  a busy process, one thread kept 14.4k (benchmarks/distill.py, docs/experiments/2026-12-21-distillation-threads-third-seed.md).
A pool that spins instead was faster idle (19.5-22.7k) and collapsed beside a busy process
(2.2-5.8k). Results do not depend on this beyond float summation order.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

import torch


@contextmanager
def torch_threads(device: torch.device | str, threads: int | None = 1) -> Iterator[None]:
    """Run the block's torch work on `threads` threads when it runs on the CPU, then restore the
    caller's count (a set/restore pair costs about 0.5 us). None, or a CUDA device, changes nothing."""
    before = torch.get_num_threads()
    if threads is None or torch.device(device).type != "cpu" or threads == before:
        yield
        return
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)
