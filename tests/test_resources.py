"""Where stages run: a plan's per-stage resources, the CLI over them, and the executor's local paths
(in this process and on a spawn pool: rows in job order, a failing task a row, not a crash)."""

import json
import os
import time

import pytest

from genbot.errors import GenbotError
from genbot.resources import STAGES, Resources, StageResources
from genbot.study.plan import PLANS, load_plan
from genbot.tasks import pool_threads, run_tasks


def test_a_plan_file_sets_resources_per_stage_and_round_trips(tmp_path):
    resources = {"experts": {"backend": "warp", "executor": "ray", "gpus": 0.25}, "distill": {"gpus": 1, "nproc": 2}}
    (tmp_path / "plan.json").write_text(json.dumps({"fractions": [1.0], "resources": resources}))
    plan = load_plan(str(tmp_path / "plan.json"))
    assert plan.resources.experts == StageResources(backend="warp", executor="ray", gpus=0.25)
    assert plan.resources.distill.nproc == 2 and plan.resources.collect == StageResources()
    assert Resources.from_dict(plan.to_dict()["resources"], "again") == plan.resources


def test_the_cli_goes_over_every_stage_and_leaves_the_rest():
    plan = PLANS["paper"].resources
    local = plan.override(executor="local", workers=None, backend=None)
    assert all(getattr(local, s).executor == "local" for s in STAGES)
    assert local.experts.backend == "warp" and local.distill.gpus == 1  # untouched fields stay the plan's
    assert plan.override() is plan


def test_a_local_pool_splits_the_cores_over_its_workers(monkeypatch):
    from genbot.study.plan import COUNT_PLANS

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(8)))
    assert pool_threads(2) == 4 and pool_threads(3) == 2 and pool_threads(16) == 1
    cpu = COUNT_PLANS["cpu-quadruped"].resources  # the CPU study: experts, students and evaluations side by side
    assert cpu.experts.workers == cpu.distill.workers == cpu.evaluate.workers == 2 and cpu.collect == StageResources()


def test_devices_follow_the_backend_and_the_gpu_request():
    assert StageResources().resolved("cpu").device == "cpu"
    assert StageResources().resolved("warp").device == "cuda:0"
    assert StageResources(gpus=0.5).resolved().device == "cuda:0"
    assert StageResources(executor="ray", device="cuda", gpus=1).resolved().device == "cuda:0"  # a task's own first GPU
    with pytest.raises(GenbotError, match="cpu backend"):
        StageResources(device="cuda:0").check()
    import torch

    if not torch.cuda.is_available():  # a stage that steps no physics (distillation) is refused only for want of a GPU
        with pytest.raises(GenbotError, match="no CUDA device"):
            StageResources(device="cuda:0").check(steps_envs=False)


def half(x: int) -> dict:
    if x < 0:
        raise ValueError(f"negative {x}")
    return {"status": "done", "value": x / 2}


@pytest.mark.parametrize("workers", [1, 2])
def test_tasks_run_in_order_and_a_failure_is_a_row(workers):
    rows = run_tasks(half, [4, -1, 6], StageResources(workers=workers), lambda x: {"job": x})
    assert [r["job"] for r in rows] == [4, -1, 6]
    assert rows[0]["value"] == 2 and rows[2]["value"] == 3
    assert rows[1]["status"] == "failed: ValueError: negative -1" and "traceback" in rows[1]
    pids = {r["pid"] for r in rows}
    assert (pids == {os.getpid()}) == (workers == 1)  # one worker runs in this process, a pool elsewhere


@pytest.mark.parametrize("workers", [1, 2])
def test_an_error_in_on_done_is_raised_after_every_job_has_run(workers):
    seen = []

    def store(row: dict) -> None:
        seen.append(row["job"])
        if row["job"] == 4:
            raise RuntimeError("cannot store 4")

    with pytest.raises(RuntimeError, match="cannot store 4"):
        run_tasks(half, [4, 6, 8], StageResources(workers=workers), lambda x: {"job": x}, store)
    assert sorted(seen) == [4, 6, 8]  # the jobs after the failed callback still ran and were handed on


def nap(x: int) -> dict:
    time.sleep(x / 5)
    return {"status": "done"}


@pytest.mark.parametrize("workers", [1, 2])
def test_a_follow_up_job_starts_ahead_of_the_queue_and_its_row_comes_last(workers):
    """The job `then` gives when 2 finishes (an expert's second chance) starts before 8, queued from
    the start: with one worker at once, with two when 2's worker frees, 0.8 s before 6's (the pool
    holds no more jobs than workers, so 8 is not yet in it)."""
    rows = run_tasks(nap, [2, 6, 8], StageResources(workers=workers), lambda x: {"job": x},
                     then=lambda job, row: [10] if job == 2 else [])
    assert [r["job"] for r in rows] == [2, 6, 8, 10] and all(r["status"] == "done" for r in rows)
    started = {r["job"]: r["started"] for r in rows}
    assert started[10] < started[8]


def threads_seen(_: int) -> dict:
    import torch

    return {"torch": torch.get_num_threads(), "sim": os.environ.get("GENBOT_SIM_THREADS")}


def test_pool_workers_run_on_their_share_of_the_cores():
    rows = run_tasks(threads_seen, [0, 1], StageResources(workers=2), lambda x: {"job": x})
    share = pool_threads(2)
    assert all(r["torch"] == share and r["sim"] == str(share) for r in rows), rows
    alone = run_tasks(threads_seen, [0], StageResources(workers=2), lambda x: {"job": x})  # one task: this process, untouched
    assert alone[0]["pid"] == os.getpid() and alone[0]["sim"] == os.environ.get("GENBOT_SIM_THREADS")


def test_auto_threads_are_the_idle_cores(monkeypatch):
    """`genbot distill --threads auto`: the cores idle over a short look at /proc/stat, rounded, at least 1."""
    from genbot import cpu_threads

    monkeypatch.setattr(cpu_threads.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    for idle_share, threads in ((1.0, 2), (0.5, 1), (0.8, 2), (0.0, 1)):
        ticks = iter([(0, 0), (round(100 * idle_share), 100)])
        monkeypatch.setattr(cpu_threads, "_idle_and_total_ticks", lambda: next(ticks))
        assert cpu_threads.auto_threads(seconds=0) == threads
    monkeypatch.undo()
    real = cpu_threads.idle_cores(seconds=0.05)  # the real /proc/stat: a share of this process's cores
    assert 0 <= real <= len(os.sched_getaffinity(0)) and cpu_threads.auto_threads(seconds=0.05) >= 1
