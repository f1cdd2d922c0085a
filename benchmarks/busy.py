"""The contended baseline the speed benchmarks share (issue 26): one busy process beside the work,
as a user's other job would be. Benchmarks run as scripts, so they import this as `busy`."""

from __future__ import annotations

import subprocess
import sys
from contextlib import contextmanager
from typing import Iterator


@contextmanager
def busy_process(on: bool = True) -> Iterator[None]:
    """`python -c 'while 1: pass'` running for the block (nothing where `on` is false)."""
    if not on:
        yield
        return
    hog = subprocess.Popen([sys.executable, "-c", "while 1: pass"])
    try:
        yield
    finally:
        hog.kill()
        hog.wait()
