"""The prepared GPU check runs every stage at toy sizes on Warp's CPU device (issue 27: until a GPU
is lent, its figures are unmeasured; this keeps the script working)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "gpu_check.py"


@pytest.mark.slow
def test_gpu_check_tiny_runs_every_stage(tmp_path):
    r = subprocess.run([sys.executable, str(SCRIPT), "--tiny", "--out", str(tmp_path), "--expert-seconds", "5"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    report = json.loads((tmp_path / "gpu_check_tiny.json").read_text())
    stages = report["stages"]
    assert {row["precision"] for row in stages["distill"]} == {"float32", "bf16"}
    assert all(row["samples_per_second"] > 0 for row in stages["distill"])
    assert stages["env"][0]["env_over_raw"] > 0 and stages["env"][0]["envs"] == 4
    assert stages["expert"]["iterations"] >= 1 and stages["expert"]["env_steps"] > 0
    assert "iterations limit reached" not in r.stdout + r.stderr  # mujoco-warp's line-search overflow print is off
    assert (tmp_path / "gpu_check_tiny.txt").read_text().startswith("GPU check on")
