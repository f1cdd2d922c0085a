"""Benchmark: an expert's PPO iteration in float32 against bfloat16 autocast on this host.

The `cpu` preset runs its update and rollout network passes in bf16 where the CPU multiplies bf16
natively (`genbot.host.native_bf16`): AMX tiles, or AVX512-BF16 dot products (Zen 4/5, Cooper
Lake and later), and in float32 elsewhere, where bf16 is emulated and slower. This measures what
that choice buys here: (1) a 1024^3 and an update-shaped [3072, 512] x [512, 256] product, float32
against bf16, on one thread; (2) a short `cpu`-preset training of quadruped/8 in a fresh process per
precision, idle, the two alternating over `--rounds` rounds (medians of collect and update
seconds per iteration after the first two). Printed: bf16/float32 speed-up per part, and what the
preset picks on this host.
Run: .venv/bin/python benchmarks/precision.py [--iterations 12] [--rounds 2] [--json F]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

from iteration_child import result, start


def matmul_rates() -> dict[str, float]:
    """GFLOP/s per dtype and shape on one thread."""
    import torch

    torch.set_num_threads(1)
    out = {}
    for name, (m, k, n) in {"1024^3": (1024, 1024, 1024), "update [3072,512]x[512,256]": (3072, 512, 256)}.items():
        for dtype in (torch.float32, torch.bfloat16):
            a, b = torch.randn(m, k, dtype=dtype), torch.randn(k, n, dtype=dtype)
            for _ in range(3):
                a @ b
            reps, t = 20, time.perf_counter()
            for _ in range(reps):
                a @ b
            out[f"{name} {str(dtype).split('.')[-1]}"] = 2 * m * k * n * reps / (time.perf_counter() - t) / 1e9
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=12)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    from genbot.host import machine_line, native_bf16

    print(machine_line())
    rates = matmul_rates()
    for name, rate in rates.items():
        print(f"  matmul {name}: {rate:.1f} GFLOP/s")
    env = {**os.environ, "OMP_WAIT_POLICY": "PASSIVE"}  # as `genbot` sets it
    runs: dict[str, list[dict[str, float]]] = {"float32": [], "bf16": []}
    for _ in range(args.rounds):
        for name, flag in (("float32", False), ("bf16", True)):
            runs[name].append(result(start(args.iterations, env, mixed_precision=flag)))
    medians = {name: {k: statistics.median(r[k] for r in rows) for k in ("collect", "update")} for name, rows in runs.items()}
    for name, m in medians.items():
        print(f"  {name:8s} collect {m['collect']:.3f} s, update {m['update']:.3f} s, iteration {m['collect'] + m['update']:.3f} s")
    ratio = {k: medians["float32"][k] / medians["bf16"][k] for k in ("collect", "update")}
    whole = sum(medians["float32"].values()) / sum(medians["bf16"].values())
    print(f"bf16 speed-up over float32: collect {ratio['collect']:.2f}x, update {ratio['update']:.2f}x, iteration {whole:.2f}x;"
          f" the preset uses {'bf16' if native_bf16('cpu') else 'float32'} here")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine_line(), "matmul_gflops": rates, "runs": runs, "medians": medians, "speedup": ratio,
                       "iteration_speedup": whole, "preset_bf16": native_bf16("cpu")}, f, indent=1)


if __name__ == "__main__":
    main()
