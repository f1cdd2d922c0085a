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

Once the paper-size URMA's step became a few large products (its first layer folded for all robots
in one product, 2026-12-25), two passive threads paid: 8.1k samples/s against 6.2k on one, idle;
beside a busy process one thread kept 6.1k and two fell to 5.2k (the `cpu` URMA: 13.2k and 13.0k,
the same). So `genbot distill` asks for `auto_threads()`: the cores that are idle when it starts.
"""

from __future__ import annotations

import os
import time
from contextlib import contextmanager
from pathlib import Path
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


def _idle_and_total_ticks() -> tuple[int, int]:
    """The host's idle (idle + iowait) and total CPU time so far, in ticks (/proc/stat's first line)."""
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    return fields[3] + fields[4], sum(fields[:8])  # user nice system idle iowait irq softirq steal


def idle_cores(seconds: float = 0.3) -> float:
    """How many of the cores this process may run on sat idle over the next `seconds`: the host's
    idle share of /proc/stat (steal counts as busy: another VM had the core) times those cores.
    Without /proc/stat, 1."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    try:
        idle0, total0 = _idle_and_total_ticks()
        time.sleep(seconds)
        idle1, total1 = _idle_and_total_ticks()
    except (OSError, ValueError, IndexError):
        return 1.0
    return cores * (idle1 - idle0) / max(1, total1 - total0)


def auto_threads(seconds: float = 0.3) -> int:
    """Torch threads for a job that scales with them idle but loses more than a thread's worth to a
    busy neighbour (distillation): the idle cores, rounded, at least 1."""
    return max(1, int(idle_cores(seconds) + 0.5))
