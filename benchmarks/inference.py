"""Benchmark: single-robot, single-step URMA inference latency on CPU, torch vs onnxruntime.

Issue 5 target: under 1 ms per step with onnxruntime (the 50 Hz control budget is 20 ms).
Both run one thread, batch 1, on the Go2-like quadruped (12 joints) and the H1-like humanoid
(19 joints); torch is the baseline measured in the same run.
Run: .venv/bin/python benchmarks/inference.py
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import genbot  # noqa: F401  (sets OMP_WAIT_POLICY=PASSIVE, as the CLI runs: before torch loads OpenMP)
import torch

from genbot.generate.importer import import_robot
from genbot.policy.urma import URMA
from genbot.policy.export import OnnxPolicyRunner, export_onnx

REPEATS = 2000


def latency(fn) -> tuple[float, float]:
    for _ in range(100):
        fn()
    samples = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    samples.sort()
    return statistics.median(samples) * 1e3, samples[int(0.99 * len(samples))] * 1e3


def main() -> None:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    model = URMA().eval()
    with tempfile.TemporaryDirectory() as tmp:
        runner = OnnxPolicyRunner(export_onnx(model, Path(tmp) / "urma.onnx"))
        print(f"{'robot':12s} {'J':>3s} {'torch median/p99 ms':>21s} {'onnxruntime median/p99 ms':>27s} {'speed-up':>9s}")
        for rid in ("quadruped/8", "humanoid/12"):
            robot = import_robot(rid)
            j = robot.description.num_joints
            d = torch.from_numpy(robot.joint_descriptors)[None]
            o, g = torch.randn(1, j, 3), torch.randn(1, 20)
            mask = torch.ones(1, j, dtype=torch.bool)
            dn, on, gn, mn = d.numpy(), o.numpy(), g.numpy(), mask.numpy()

            def run_torch() -> None:
                with torch.inference_mode():
                    model(d, o, g, mask)

            t_med, t_p99 = latency(run_torch)
            o_med, o_p99 = latency(lambda: runner(dn, on, gn, mn))
            print(f"{rid:12s} {j:3d} {t_med:10.3f} / {t_p99:8.3f} {o_med:14.3f} / {o_p99:8.3f} {t_med / o_med:9.2f}x")


if __name__ == "__main__":
    main()
