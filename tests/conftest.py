"""Shared fixtures: one full GenBot-1K generation per test session, reused by every test."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede the first mujoco import

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
ROBOTS = SHARED / "robots"
PAPER = SHARED / "paper" / "000_fd2b263321e4b7df.txt"


@pytest.fixture(scope="session")
def dataset(tmp_path_factory) -> tuple[Path, object]:
    from genbot.generate.dataset import generate

    out = tmp_path_factory.mktemp("genbot1k")
    report = generate(out, jobs=2)
    return out, report


def shared_file(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"{path} not present (third-party files live in ../shared)")
    return path
