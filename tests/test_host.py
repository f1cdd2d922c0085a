"""Worker pools die with their parent (issue 30: a killed `generate` left its workers orphaned)."""

import os
import signal
import subprocess
import sys
import time

import pytest

PARENT = """
import multiprocessing, os, sys, time
from concurrent.futures import ProcessPoolExecutor
from genbot.host import die_with_parent

def pid_then_sleep(_):
    return os.getpid()

if __name__ == "__main__":
    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"), initializer=die_with_parent)
    print(pool.submit(pid_then_sleep, 0).result(), flush=True)
    time.sleep(120)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_killed_parent_takes_its_pool_workers_with_it(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    worker = int(parent.stdout.readline())
    assert _alive(worker)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    while _alive(worker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(worker)


STOPPED_PARENT = """
import os, signal, sys, time
from genbot.resources import StageResources
from genbot.tasks import run_tasks

def saves_and_stops_on_sigterm(i):
    # as an expert does: SIGTERM means save, then KeyboardInterrupt; the worker itself lives on
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    with open(sys.argv[1], "a") as f:
        f.write(f"{i} {os.getpid()}\\n")
    while not stop:
        time.sleep(0.05)
    raise KeyboardInterrupt

if __name__ == "__main__":
    run_tasks(saves_and_stops_on_sigterm, [0, 1, 2, 3], StageResources(workers=2), label=lambda i: {"job": i})
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_pool_workers_of_a_killed_parent_take_no_queued_job(tmp_path):
    """Two workers, four jobs (the pool queues the third already): the parent is killed while the
    first two run; their tasks stop on the SIGTERM that follows (save, then KeyboardInterrupt, as an
    expert does), and the workers then exit without starting jobs 2 and 3 (a stopped `study` once
    trained two orphan experts this way)."""
    script, started = tmp_path / "parent.py", tmp_path / "started.txt"
    script.write_text(STOPPED_PARENT)
    parent = subprocess.Popen([sys.executable, str(script), str(started)])
    deadline = time.monotonic() + 60
    while (not started.is_file() or len(started.read_text().splitlines()) < 2) and time.monotonic() < deadline:
        time.sleep(0.1)
    workers = [int(line.split()[1]) for line in started.read_text().splitlines()]
    try:
        assert len(workers) == 2 and all(_alive(pid) for pid in workers)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 15
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(pid) for pid in workers)
        assert sorted(int(line.split()[0]) for line in started.read_text().splitlines()) == [0, 1]
    finally:  # a failure leaves no orphan behind
        parent.kill()
        for pid in filter(_alive, workers):
            os.kill(pid, signal.SIGKILL)
