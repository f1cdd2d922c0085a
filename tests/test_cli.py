"""The CLI as a user meets it: subprocesses, exit codes, one-line errors, nothing half-written."""

import json
import subprocess
import sys

import pytest


def genbot(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "genbot.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_generate_stats_describe_split(tmp_path):
    out = tmp_path / "ds"
    r = genbot("generate", str(out), "--ids", "quadruped/8,humanoid/12,hexapod/8", "--jobs", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "sag" in r.stdout
    assert json.loads((out / "index.json").read_text())["robots"][0]["id"] == "humanoid/0012"
    r = genbot("stats", str(out))
    assert r.returncode == 0, r.stderr
    assert (out / "stats.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = genbot("describe", "quadruped/8", "--json")
    meta = json.loads(r.stdout)
    assert meta["robot_class"] == "quadruped" and len(meta["joint_descriptors"]) == 12
    r = genbot("describe", str(out / "humanoid" / "0012" / "robot.xml"))
    assert r.returncode == 0 and "left_knee_joint" in r.stdout
    r = genbot("split", "quadruped:train@0.05", "--json")
    assert len(json.loads(r.stdout)) == 13


@pytest.mark.parametrize(
    "args,needle",
    [
        (("describe", "quadruped/999"), "quadruped indices"),
        (("train-expert", "quadruped/8", "--preset", "gpu"), "no CUDA device"),
        (("evaluate", "missing.pt", "quadruped/8"), "policy missing.pt"),
        (("study", "plan.json", "--out", "study"), "genbot: error: plan"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, needle):
    """Through the installed entry point, as a user's shell sees it; tests/test_bad_input.py runs the
    whole table in-process."""
    (tmp_path / "plan.json").write_text('{"fractions": [-0.5]}')
    before = sorted(p.name for p in tmp_path.rglob("*"))
    r = genbot(*args, cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("genbot: error:")
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


@pytest.mark.slow
def test_a_run_on_a_robot_file_still_finds_its_robot_from_another_folder(tmp_path):
    from conftest import ROBOTS, shared_file

    urdf = tmp_path / "robots" / "go2.urdf"
    urdf.parent.mkdir()
    urdf.write_text(shared_file(ROBOTS / "unitree_go2.urdf").read_text())
    (tmp_path / "a").mkdir()
    r = genbot("train-expert", "../robots/go2.urdf", "--iterations", "1", "--envs", "8", "--out", "run", cwd=tmp_path / "a")
    assert r.returncode == 0, r.stderr
    config = json.loads((tmp_path / "a/run/config.json").read_text())
    assert config["robot"] == "../../robots/go2.urdf"  # relative to the run folder
    (tmp_path / "b").mkdir()
    r = genbot("collect", "../a/run", "--steps", "10", "--envs", "4", "--out", "demo.h5", cwd=tmp_path / "b")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "b/demo.h5").is_file()


def test_importing_genbot_makes_openmp_wait_passively_unless_the_user_chose():
    """Spinning OpenMP pools stall beside a busy process, so any entry point that imports genbot
    before torch (the CLI, a benchmark, a script) gets a passive pool; a value of the user's wins."""
    import os

    probe = "import genbot, os; print(os.environ['OMP_WAIT_POLICY'])"
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env).stdout.strip() == "PASSIVE"
    env["OMP_WAIT_POLICY"] = "ACTIVE"
    assert subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env).stdout.strip() == "ACTIVE"
