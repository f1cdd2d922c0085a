"""Every stage of a study through Ray on a local two-CPU cluster, and a task whose worker is killed
mid-run: retried, it resumes from its last checkpoint (issue 27)."""

import os
import signal
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest

from genbot.experts.fanout import run_experts
from genbot.io import read_json, read_jsonl
from genbot.resources import STAGES, Resources, StageResources
from genbot.study.plan import PLANS

ray = pytest.importorskip("ray")

ON_RAY = Resources(**{stage: StageResources(executor="ray") for stage in STAGES})
ONE_CURVE = replace(PLANS["tiny"], name="ray", fractions=(1.0,), data_fractions=(1.0,), pool_size=1, curves=("C4",),
                    expert_iterations=2, expert_envs=16, collect_steps=30, collect_envs=8, distill_epochs=1, eval_envs=4,
                    eval_steps=50, test_robots={"quadruped": [20], "hexapod": [8], "humanoid": [31]}, resources=ON_RAY)
TINY = dict(num_envs=16, num_steps_per_env=8, hidden_dims=(32, 32))


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_every_stage_of_a_study_runs_as_ray_tasks(cluster, tmp_path):
    from genbot.study.runner import run_study

    summary = run_study(ONE_CURVE, tmp_path, log=lambda m: None)
    assert {p["curve"] for p in summary["points"]} == {"C4"}
    rows = read_jsonl(tmp_path / "tasks.jsonl")
    assert {r["stage"] for r in rows} == set(STAGES)
    assert all(not r["status"].startswith("failed") for r in rows), rows
    assert all(r["pid"] != os.getpid() for r in rows)  # none ran in this process
    assert len([r for r in rows if r["stage"] == "evaluate"]) == 3
    assert len(list((tmp_path / "demos").glob("*.h5"))) == 3


def test_a_follow_up_job_runs_as_a_ray_task_once_its_job_is_done(cluster):
    from genbot.tasks import run_tasks

    rows = run_tasks(dict, [{"job": 4}, {"job": 6}], StageResources(executor="ray"), lambda x: {},
                     then=lambda job, row: [{"job": 5}] if job["job"] == 4 else [])
    assert [r["job"] for r in rows] == [4, 6, 5] and all(r["pid"] != os.getpid() for r in rows)


def _task_pid(timeout: float) -> int:
    """The worker process running a task (Ray titles it after the function it runs)."""
    end = time.time() + timeout
    while time.time() < end:
        for proc in Path("/proc").iterdir():
            try:
                if proc.name.isdigit() and (proc / "cmdline").read_bytes().startswith(b"ray::_ray_guarded"):
                    return int(proc.name)
            except OSError:
                continue
        time.sleep(0.2)
    raise AssertionError("no Ray worker is running the task")


def test_a_killed_task_is_retried_and_resumes_from_its_checkpoint(cluster, tmp_path):
    out = tmp_path / "quadruped" / "0008"
    result = {}
    thread = threading.Thread(target=lambda: result.update(rows=run_experts(
        ["quadruped/0008"], tmp_path, "cpu", StageResources(executor="ray", retries=1), iterations=300,
        overrides={**TINY, "save_interval": 5})))
    thread.start()
    pid = _task_pid(120)
    end = time.time() + 180
    while not (out / "latest.pt").is_file() and time.time() < end:  # what a resume reads (written after model_<it>.pt)
        time.sleep(0.2)
    assert not (out / "metrics.json").is_file(), "the run finished before it could be killed"
    os.kill(pid, signal.SIGKILL)
    thread.join(600)
    row = result["rows"][0]
    assert row["status"] == "trained" and row["pid"] != pid, row
    metrics = read_json(out / "metrics.json")
    assert metrics["iterations"] == 300 and metrics["resumed_at"] >= 5  # it went on from a checkpoint, not from 0


def test_a_single_command_runs_as_a_ray_task(cluster, tmp_path, monkeypatch, capsys):
    from genbot.cli import main

    monkeypatch.chdir(tmp_path)  # the task runs in the caller's folder: a relative --json lands here
    code = main(["evaluate", "zoo:expert/quadruped/0011", "quadruped/11", "--envs", "4", "--executor", "ray", "--json", "e.json"])
    assert code == 0, capsys.readouterr().err
    assert "quadruped/11" in capsys.readouterr().out  # the worker's table, printed here
    assert read_json(tmp_path / "e.json")["results"][0]["robot"] == "quadruped/11"
