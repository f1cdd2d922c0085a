"""A `cpu`-preset training of quadruped/8 in a fresh process, for the benchmarks that time PPO
iterations (`contention.py`, `side_by_side.py`): the OpenMP wait policy and the thread count
must be set before the process starts its runtimes, so each measurement is its own process."""

from __future__ import annotations

import json
import subprocess
import sys

CHILD = r"""
import json, statistics, sys, tempfile
import torch  # before genbot, whose import sets OMP_WAIT_POLICY=PASSIVE: the parent chooses the policy, or leaves libgomp's default
from pathlib import Path
from genbot.experts.config import expert_config
from genbot.experts.train import train_expert
from genbot.generate.importer import import_robot
if int(sys.argv[2]):
    torch.set_num_threads(int(sys.argv[2]))
rows = []
with tempfile.TemporaryDirectory() as tmp:
    train_expert(import_robot("quadruped/8"), Path(tmp), expert_config("cpu", save_interval=10**6, **json.loads(sys.argv[3])),
                 iterations=int(sys.argv[1]),
                 on_iteration=rows.append)
rows = rows[2:]
print(json.dumps({k: statistics.median(r[f"/perf/{k}_s"] for r in rows) for k in ("collect", "update")}))
"""


def start(iterations: int, env: dict[str, str], threads: int = 0, **overrides) -> subprocess.Popen:
    """The training, started; `threads` 0 leaves torch's default; `overrides` go over the preset's
    fields (`mixed_precision=False`). `result` reads its medians."""
    return subprocess.Popen([sys.executable, "-c", CHILD, str(iterations), str(threads), json.dumps(overrides)], env=env,
                            stdout=subprocess.PIPE, text=True)


def result(proc: subprocess.Popen) -> dict[str, float]:
    """The median collect and update seconds of a started training, after its first two iterations."""
    stdout, _ = proc.communicate()
    if proc.returncode:
        raise SystemExit(f"benchmark: a training exited with {proc.returncode}")
    return json.loads(stdout.strip().splitlines()[-1])
