"""Benchmark: distillation throughput (both batching modes, one thread against two) against this
run's arithmetic limit, and loader RAM as the dataset grows.

Data: demonstration files written by the collector's own writer (`genbot.data.demos`), for a mix
of quadrupeds, hexapods and humanoids (12 to 30 joints), filled with random values: throughput
and memory do not depend on the numbers. (1) Training samples/s of `distill` with the paper-size
and the `cpu` URMA (`--sizes`) for `per-robot` (batch 64 x 8 accumulation) and `mixed` (batch 512
in per-robot segments), one epoch each in a fresh process, same data, same buffer, under the CLI's
OpenMP wait policy (PASSIVE), on one torch thread and on two (`genbot distill --threads auto` takes
two on an idle 2-core host, one beside a busy process); with `--against SRC` (another tree's `src`,
such as a worktree of an earlier commit) every configuration also runs on that tree, the before of
a before/after. All configurations alternate over `--rounds` rounds (medians), so a host whose
speed drifts slows all alike. Printed: mixed/per-robot, two/one threads, this tree against each
other one, and the target (paper-size per-robot >= 8,000 samples/s on 2 cores, issue 26). `--busy`
runs it all beside one busy process (`python -c 'while 1: pass'`). (2) The arithmetic limit of
this machine in this run: the URMA's matmul FLOPs per sample (forward + backward, counted by
`torch.utils.flop_counter`) and a sustained float32 matmul probe on 2 threads before and after, so
a run on a slow host reads as a share of what the host can do. (3) Peak RSS of a process that
streams one epoch through the slice loader with a fixed 8-slice buffer, for the dataset and for
4x as many robots: with a buffer-bounded loader the two peaks match. `--profile` prints where
one paper-size per-robot optimizer step spends its time (torch.profiler) instead. `--ddp` times,
instead, one paper-size per-robot student as the study's DDP task (`genbot.study.jobs`, torchrun,
2 processes of one thread, each taking half of every batch: the same optimizer steps) against one
process on one thread (the baseline), alternating over the rounds. `--spin` times, instead, one
paper-size per-robot epoch through `genbot distill` on one thread of a passive OpenMP pool (the
default, the baseline) against two threads of a spinning one (`OMP_WAIT_POLICY=ACTIVE`, chosen
before torch loads, so each in its own process), alternating; with `--busy`, beside a busy process.
Run: .venv/bin/python benchmarks/distill.py [--rounds N] [--busy] [--sizes paper cpu] [--against OLD/src] [--profile | --ddp | --spin]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import genbot  # noqa: E402, F401  (sets OMP_WAIT_POLICY=PASSIVE, as the CLI runs: before torch loads OpenMP)

import numpy as np  # noqa: E402
import torch  # noqa: E402
from busy import busy_process  # noqa: E402

SRC = Path(__file__).resolve().parents[1] / "src"
ROBOTS = ("quadruped/8", "quadruped/120", "hexapod/8", "hexapod/300", "humanoid/12", "humanoid/300")
STEPS, ENVS = 200, 256


def write_files(folder: Path, copies: int) -> list[Path]:
    from genbot.data.demos import _create
    from genbot.data.config import CollectConfig
    from genbot.generate.importer import import_robot

    rng = np.random.default_rng(0)
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    for c in range(copies):
        for rid in ROBOTS:
            robot = import_robot(rid)
            path = folder / f"{rid.replace('/', '_')}_{c}.h5"
            with _create(path, CollectConfig(steps=STEPS, num_envs=ENVS), robot, rid, "random") as f:
                for name in ("joint_obs", "general_obs", "actions"):
                    f[name][...] = rng.standard_normal(f[name].shape, dtype=np.float32) * 0.3
                f.attrs["steps_written"] = STEPS
            files.append(path)
    return files


def stream_peak_rss(files: list[str]) -> None:
    """Child process: one epoch through the loader; prints peak RSS in MB."""
    from genbot.distill.data import SliceLoader, make_slices, open_robots

    robots = open_robots([Path(f) for f in files])
    loader = SliceLoader(robots, make_slices(robots, "train", 100, 128, 100), "mixed", 512, 8, 1)
    samples = sum(len(b) for b in loader)
    print(json.dumps({"samples": samples, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


def one_epoch(tree: str, size: str, mode: str, threads: int, files: list[Path], out: Path) -> dict:
    """One epoch of `distill` in a fresh process importing genbot from `tree` (a src folder): its
    history row and best validation loss."""
    cmd = [sys.executable, __file__, "--epoch", size, mode, str(threads), str(out), *map(str, files)]
    done = subprocess.run(cmd, env={**os.environ, "PYTHONPATH": tree}, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def epoch_child(size: str, mode: str, threads: str, out: str, files: list[str]) -> None:
    """Child process: one epoch (the throughput rounds' unit); prints its row as JSON."""
    from genbot.distill.config import DistillConfig
    from genbot.distill.train import distill
    from genbot.policy.config import URMA_PRESETS

    cfg = DistillConfig(mode=mode, epochs=1, buffer_slices=8, repeat=1, model=URMA_PRESETS[size])
    metrics = distill([Path(f) for f in files], Path(out), cfg, threads=int(threads))
    print(json.dumps({**metrics["history"][0], "best_val_loss": metrics["best_val_loss"]}))


def _window(joints: list[int]):
    """One per-robot optimizer step's window: 8 one-robot mini-batches of 64 over this mix's joint counts."""
    from genbot.distill.data import Batch

    return [Batch(torch.randn(j, 18), torch.randn(64, j, 3), torch.randn(64, 20), torch.randn(64, j), None, k) for k, j in enumerate(joints)]


def _joints() -> list[int]:
    from genbot.generate.importer import import_robot

    return [import_robot(rid).description.num_joints for rid in ROBOTS] + [12, 18]


def flops_per_sample(size: str) -> float:
    """Matmul FLOPs of one training sample, forward and backward, for a URMA preset (per-robot window)."""
    from torch.utils.flop_counter import FlopCounterMode

    from genbot.distill.objective import window_loss
    from genbot.policy.config import URMA_PRESETS
    from genbot.policy.urma import URMA

    model, window = URMA(URMA_PRESETS[size]), _window(_joints())
    with FlopCounterMode(display=False) as counter:
        window_loss(model, window).backward()
    return counter.get_total_flops() / sum(len(b) for b in window)


def matmul_gflops(seconds: float = 3.0, n: int = 1024) -> float:
    """Sustained float32 matmul rate of this process's threads (n x n by n x n, repeated)."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        a @ b
        count += 1
    return 2 * n**3 * count / (time.perf_counter() - start) / 1e9


def profile_step() -> None:
    """One paper-size per-robot optimizer step, profiled over 5 steps after 3 warm-up ones."""
    from torch.profiler import ProfilerActivity, profile

    from genbot.distill.config import DistillConfig
    from genbot.distill.objective import adamw, window_loss
    from genbot.policy.urma import URMA

    model = URMA()
    optimizer = adamw(model, DistillConfig.learning_rate, DistillConfig.weight_decay, DistillConfig.betas)
    joints = _joints()

    def step() -> None:
        optimizer.zero_grad(set_to_none=True)
        window_loss(model, _window(joints)).backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        optimizer.step()

    for _ in range(3):
        step()
    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        for _ in range(5):
            step()
    print(prof.key_averages(group_by_input_shape=True).table(sort_by="self_cpu_time_total", row_limit=25, max_shapes_column_width=60))


def compare_ddp(files: list[Path], tmp: Path, rounds: int) -> None:
    """Paper-size per-robot samples/s of one student: 2 DDP processes against 1 process, 1 thread each."""
    from genbot.distill.config import DistillConfig
    from genbot.io import read_json
    from genbot.study.jobs import DistillTask, distill_task

    cfg = DistillConfig(mode="per-robot", epochs=1, buffer_slices=8, repeat=1)
    rates: dict[int, list[float]] = {1: [], 2: []}
    for r in range(rounds):
        for nproc in rates:
            out = tmp / f"ddp_{nproc}_{r}"
            status = distill_task(DistillTask(tuple(map(str, files)), str(out), cfg, nproc=nproc))["status"]
            (row,) = read_json(out / "metrics.json")["history"]
            rates[nproc].append(row["samples_per_second"])
            print(f"paper URMA per-robot, {nproc} process(es) x 1 thread, round {r + 1}: {rates[nproc][-1]:8.0f} samples/s "
                  f"({row['updates']} optimizer steps of {cfg.batch_size * cfg.accumulation} samples, {status})", flush=True)
    one, two = (statistics.median(rates[n]) for n in (1, 2))
    print(f"paper URMA per-robot medians: 1 process {one:.0f}, 2 DDP processes {two:.0f} samples/s; 2 / 1: {two / one:.2f}x; "
          f"2 processes / the 8,000 samples/s target: {two / 8000:.2f}x")


def compare_spin(files: list[Path], tmp: Path, rounds: int) -> None:
    """Paper-size per-robot samples/s of `genbot distill`: 1 thread of a passive pool against 2 of a
    spinning one."""
    from genbot.io import read_json

    setups = (("1 thread, passive pool", "PASSIVE", 1), ("2 threads, spinning pool", "ACTIVE", 2))
    rates: dict[str, list[float]] = {label: [] for label, _, _ in setups}
    for r in range(rounds):
        for label, policy, threads in setups:
            out = tmp / f"spin_{policy}_{r}"
            cmd = [sys.executable, "-m", "genbot.cli", "distill", "--data", str(files[0].parent), "--out", str(out), "--mode", "per-robot",
                   "--epochs", "1", "--buffer-slices", "8", "--repeat", "1", "--threads", str(threads)]
            subprocess.run(cmd, check=True, capture_output=True, env={**os.environ, "OMP_WAIT_POLICY": policy})
            (row,) = read_json(out / "metrics.json")["history"]
            rates[label].append(row["samples_per_second"])
            print(f"paper URMA per-robot, {label:24s} round {r + 1}: {rates[label][-1]:8.0f} samples/s", flush=True)
    med = {label: statistics.median(v) for label, v in rates.items()}
    (one, base), (two, spin) = med.items()
    print(f"paper URMA per-robot medians: {one} {base:.0f}, {two} {spin:.0f} samples/s; spinning / passive: {spin / base:.2f}x; "
          f"against the 8,000 samples/s target: {base / 8000:.2f}x and {spin / 8000:.2f}x", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2, help="rounds of both modes per model size (default: 2)")
    parser.add_argument("--busy", action="store_true", help="run the throughput rounds beside one busy process")
    parser.add_argument("--profile", action="store_true", help="profile one paper-size per-robot step instead")
    parser.add_argument("--ddp", action="store_true", help="time one student on 2 DDP processes against 1 process instead")
    parser.add_argument("--spin", action="store_true", help="time 1 passive thread against 2 spinning ones instead (paper size, per-robot)")
    parser.add_argument("--sizes", nargs="+", default=["paper", "cpu"], choices=["paper", "cpu", "tiny"], help="URMA presets (default: paper cpu)")
    parser.add_argument("--against", action="append", metavar="SRC",
                        help="another genbot src folder (e.g. a worktree of an earlier commit) to time beside this one, alternating (repeatable)")
    parser.add_argument("--stream", nargs="+", metavar="FILE", help=argparse.SUPPRESS)  # the RSS probe's own subprocess
    parser.add_argument("--epoch", nargs="+", help=argparse.SUPPRESS)  # a throughput round's own subprocess
    args = parser.parse_args()
    if args.stream:
        stream_peak_rss(args.stream)
        return
    if args.epoch:
        epoch_child(*args.epoch[:4], args.epoch[4:])
        return
    if args.rounds < 1:
        parser.error(f"--rounds {args.rounds}: expected a positive integer")
    torch.set_num_threads(2)
    if args.profile:
        profile_step()
        return
    from genbot.host import machine_line

    print(machine_line())
    probes = [matmul_gflops()]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = write_files(tmp / "x1", 1)
        if args.ddp:
            compare_ddp(base, tmp, args.rounds)
            return
        if args.spin:
            with busy_process(args.busy):
                compare_spin(base, tmp, args.rounds)
            return
        big = write_files(tmp / "x4", 4)
        trees = [str(SRC)] + [str(Path(a).resolve()) for a in args.against or []]
        per_robot_rate = {}
        with busy_process(args.busy):
            for size in args.sizes:
                keys = [(tree, t, m) for tree in trees for t in (1, 2) for m in ("per-robot", "mixed")]
                rates: dict[tuple[str, int, str], list[float]] = {key: [] for key in keys}
                for r in range(args.rounds):
                    for tree, threads, mode in keys:
                        start = time.perf_counter()
                        row = one_epoch(tree, size, mode, threads, base, tmp / f"run_{size}_{mode}_{threads}_{r}_{trees.index(tree)}")
                        rates[tree, threads, mode].append(row["samples_per_second"])
                        print(f"{size:5s} URMA {mode:10s} {threads} thread(s) {tree} round {r + 1}: {row['samples_per_second']:8.0f} samples/s "
                              f"(epoch incl. validation {time.perf_counter() - start:.0f} s, val loss {row['best_val_loss']:.5f})", flush=True)
                med = {key: statistics.median(v) for key, v in rates.items()}
                for tree in trees:
                    (one, one_mixed), (two, two_mixed) = ((med[tree, t, "per-robot"], med[tree, t, "mixed"]) for t in (1, 2))
                    print(f"{size:5s} URMA medians, {tree}: per-robot {one:.0f} (1 thread) / {two:.0f} (2 threads), mixed {one_mixed:.0f} / {two_mixed:.0f} "
                          f"samples/s; mixed / per-robot {one_mixed / one:.2f}x and {two_mixed / two:.2f}x; 2 / 1 threads: per-robot {two / one:.2f}x, "
                          f"mixed {two_mixed / one_mixed:.2f}x" + (f"; per-robot / the 8,000 samples/s target: {one / 8000:.2f}x (1 thread), "
                                                                   f"{two / 8000:.2f}x (2 threads)" if size == "paper" else ""), flush=True)
                for tree in trees[1:]:
                    print(f"{size:5s} URMA {trees[0]} / {tree}: " + ", ".join(
                        f"{m} {t} thread(s) {med[trees[0], t, m] / med[tree, t, m]:.2f}x" for t in (1, 2) for m in ("per-robot", "mixed")), flush=True)
                per_robot_rate[size] = med[trees[0], 1, "per-robot"]
        probes.append(matmul_gflops())
        limit = statistics.mean(probes)
        print(f"matmul probe (float32, {torch.get_num_threads()} threads, idle): {probes[0]:.0f} GFLOP/s before, {probes[1]:.0f} after")
        for size, rate in per_robot_rate.items():
            flops = flops_per_sample(size)
            print(f"{size:5s} URMA: {flops / 1e6:.1f} MFLOP per sample (matmuls, forward + backward); arithmetic limit "
                  f"{limit * 1e9 / flops:.0f} samples/s; per-robot (1 thread) at {rate * flops / (limit * 1e9):.0%} of it"
                  + (f"; 8,000 samples/s would need {8000 * flops / (limit * 1e9):.0%}" if size == "paper" else ""))
        for label, files in (("1x", base), ("4x", big)):
            out = subprocess.run([sys.executable, __file__, "--stream", *map(str, files)], capture_output=True, text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            size = sum(Path(f).stat().st_size for f in files) / 2**20
            print(f"dataset {label}: {len(files):2d} robots, {size:6.0f} MB on disk, {r['samples']} samples streamed, peak RSS {r['peak_rss_mb']:.0f} MB")


if __name__ == "__main__":
    main()
