"""Where a result comes from: the machine (its speed and bf16 support) and the project commit.

Zoo entries and benchmarks record both, since training speed scales with the CPU and a stored
policy is only as reproducible as the code that trained it.
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
from pathlib import Path

from genbot.errors import GenbotError

BACKENDS = ("cpu", "warp")
"""The physics backends: mujoco.batch on the CPU, mujoco-warp on a GPU."""


def bf16_isa() -> str | None:
    """How this CPU multiplies bfloat16 matrices natively: "AMX" tiles (Sapphire Rapids and later)
    or "AVX512-BF16" dot products (Cooper Lake, Zen 4 and 5); None where oneDNN emulates bf16,
    slower than float32 (a 2048^3 product at 0.3-35 GFLOP/s against 150-168 in float32 on Zen 3
    and Skylake). On a Zen 5 core, update-shaped bf16 products ran 4.7x its float32 rate
    (benchmarks/precision.py)."""
    import torch

    if torch.cpu._is_amx_tile_supported():
        return "AMX"
    if torch.cpu._is_avx512_bf16_supported():
        return "AVX512-BF16"
    return None


def native_bf16(device: str) -> bool:
    """Whether `device` multiplies bfloat16 matrices natively (`bf16_isa` on a CPU, or a CUDA GPU with
    bf16); elsewhere bf16 autocast is emulated and slower than float32."""
    import torch

    if torch.device(device).type == "cuda":
        return torch.cuda.is_bf16_supported()
    return bf16_isa() is not None


def machine_line() -> str:
    """The CPU a measurement comes from, as zoo entries and benchmarks record it: training speed
    scales with it (a CPU with native bf16 runs the preset's update in bf16)."""
    import torch

    try:
        block = Path("/proc/cpuinfo").read_text().split("\n\n")[0]
        info = {k.strip(): v.strip() for k, v in (line.split(":", 1) for line in block.splitlines() if ":" in line)}
        model = f"{info['model name']} (family {info['cpu family']}, model {info['model']})"  # a VM may hide the name
    except (OSError, KeyError):
        model = platform.processor() or platform.machine()
    return f"{model}, {os.cpu_count()} cores, native bf16 {bf16_isa() or 'no'}, torch {torch.__version__}"


def project_commit() -> str:
    """The checkout's commit, `+dirty` when tracked source differs from it; `unknown` outside git."""
    repo = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no", "src"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def die_with_parent() -> None:
    """A worker-pool initializer: on Linux the kernel sends this process SIGTERM when its parent
    dies, so a killed `generate` or `experts` leaves no orphaned workers (elsewhere: nothing)."""
    import ctypes
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    PR_SET_PDEATHSIG = 1
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:  # no glibc (musl, a sandbox): the pool still shuts down with a living parent
        return
    if os.getppid() == 1:  # the parent died before the call
        os._exit(1)


def check_device(backend: str | None, device: str) -> None:
    """One error line, before any work, for a device this machine does not have (`backend` None: a
    stage that steps no physics, such as distillation)."""
    if backend is not None and backend not in BACKENDS:
        raise GenbotError(f"--backend {backend}: expected one of {', '.join(BACKENDS)}")
    if device == "cpu":
        return
    if not re.fullmatch(r"cuda(:\d+)?", device):
        raise GenbotError(f"--device {device}: expected cpu or cuda[:N]")
    if backend == "cpu":
        raise GenbotError(f"--device {device}: the cpu backend (mujoco.batch) runs on the CPU; use --backend warp for a GPU")
    import torch

    if not torch.cuda.is_available():
        raise GenbotError(f"--device {device}: no CUDA device on this machine (torch {torch.__version__})")
    index = int(device.split(":")[1]) if ":" in device else 0
    if index >= torch.cuda.device_count():
        raise GenbotError(f"--device {device}: this machine has {torch.cuda.device_count()} CUDA device(s), 0..{torch.cuda.device_count() - 1}")
