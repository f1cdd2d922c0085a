"""Benchmark: distillation throughput (both batching modes) and loader RAM as the dataset grows.

Data: demonstration files written by the collector's own writer (`genbot.data.demos`), for a mix
of quadrupeds, hexapods and humanoids (8 to 23 joints), filled with random values: throughput
and memory do not depend on the numbers. (1) Training samples/s of `distill` with the paper-size
URMA for `per-robot` (batch 64 x 8 accumulation) and `mixed` (batch 512, padded), one epoch each,
same data, same buffer; the ratio mixed/per-robot. (2) Peak RSS of a process that streams one
epoch through the slice loader with a fixed 8-slice buffer, for the dataset and for 4x as many
robots: with a buffer-bounded loader the two peaks match.
Run: .venv/bin/python benchmarks/distill.py
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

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


def main() -> None:
    if len(sys.argv) > 2 and sys.argv[1] == "--stream":
        stream_peak_rss(sys.argv[2:])
        return
    from genbot.distill.train import distill
    from genbot.distill.config import DistillConfig

    torch.set_num_threads(2)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = write_files(tmp / "x1", 1)
        big = write_files(tmp / "x4", 4)
        rates = {}
        for mode in ("per-robot", "mixed"):
            cfg = DistillConfig(mode=mode, epochs=1, buffer_slices=8, repeat=1)
            start = time.perf_counter()
            metrics = distill(base, tmp / f"run_{mode}", cfg)
            rates[mode] = metrics["history"][0]["samples_per_second"]
            print(f"{mode:10s}: {rates[mode]:8.0f} samples/s (epoch incl. validation {time.perf_counter() - start:.0f} s, "
                  f"val loss {metrics['best_val_loss']:.4f})", flush=True)
        print(f"mixed / per-robot throughput: {rates['mixed'] / rates['per-robot']:.2f}x")
        for label, files in (("1x", base), ("4x", big)):
            out = subprocess.run([sys.executable, __file__, "--stream", *map(str, files)], capture_output=True, text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            size = sum(Path(f).stat().st_size for f in files) / 2**20
            print(f"dataset {label}: {len(files):2d} robots, {size:6.0f} MB on disk, {r['samples']} samples streamed, peak RSS {r['peak_rss_mb']:.0f} MB")


if __name__ == "__main__":
    main()
