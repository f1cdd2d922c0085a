"""What a demonstration collection records (torch-free: the CLI reads its defaults)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CollectConfig:
    steps: int = 600
    num_envs: int = 4096
    float16: bool = False
    compression: str | None = None  # None, "gzip" or "lzf"
    backend: str = "cpu"
    device: str = "cpu"
    seed: int = 7
