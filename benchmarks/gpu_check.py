"""The prepared GPU check (issue 27): one run, at most 8 minutes on one GPU, one JSON and one table.

Stages, each skipped with its reason when a package it needs is missing (the JSON says which ran):
1. distillation: training-step throughput of the paper-size URMA (forward, backward, AdamW) on
   device-resident batches of one robot and of four mixed robots (`forward_segments`), float32
   and bf16 autocast (the loader is not in it: it measures what the arithmetic allows);
2. env: `warp` env control steps/s at 1,024, 4,096 and 8,192 envs for quadruped/8, hexapod/8 and
   humanoid/12, beside the raw mujoco-warp rate of the same model in the same run (goal >= 0.8);
3. expert: quadruped/8 trained for `--expert-seconds` with the `gpu` preset, evaluated under the
   paper's protocol; env steps/s including the PPO updates.
Peak GPU memory is recorded per stage (torch's allocator plus, for warp, the device's used memory).
`--tiny` runs every stage at toy sizes on Warp's CPU device and torch's CPU (the test suite does).
Run: bash benchmarks/gpu_check.sh (GPU) or .venv/bin/python benchmarks/gpu_check.py --tiny --out DIR
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import torch

ROBOTS = ("quadruped/8", "hexapod/8", "humanoid/12")


def sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def peak_memory(device: str) -> dict[str, float]:
    if not device.startswith("cuda"):
        return {}
    free, total = torch.cuda.mem_get_info()
    return {"torch_peak_gib": torch.cuda.max_memory_allocated() / 2**30, "device_used_gib": (total - free) / 2**30}


def timed(fn: Callable[[], None], device: str, seconds: float, warmup: int = 3) -> tuple[int, float]:
    """Calls and wall seconds of `fn` run for about `seconds` after `warmup` calls."""
    for _ in range(warmup):
        fn()
    sync(device)
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        fn()
        calls += 1
    sync(device)
    return calls, time.perf_counter() - start


def stage_distill(device: str, batch: int, seconds: float) -> list[dict[str, Any]]:
    from genbot import spec
    from genbot.policy.urma import URMA
    from genbot.policy.config import URMA_PRESETS

    rows = []
    for mixed in (False, True):
        for precision in ("float32", "bf16"):
            torch.manual_seed(0)
            model = URMA(URMA_PRESETS["paper"]).to(device)
            optimizer = torch.optim.AdamW(model.parameters(), lr=3e-4)
            joints = (12, 18, 19, 12) if mixed else (12,)
            per = batch // len(joints)
            parts = [(torch.randn(j, spec.DESCRIPTOR_DIM, device=device), torch.randn(per, j, spec.JOINT_OBS_DIM, device=device),
                      torch.randn(per, spec.GENERAL_DIM, device=device), torch.randn(per, j, device=device)) for j in joints]
            autocast = torch.autocast(torch.device(device).type, dtype=torch.bfloat16, enabled=precision == "bf16")

            def step() -> None:
                with autocast:
                    if mixed:
                        preds = model([p[0] for p in parts], [p[1] for p in parts], [p[2] for p in parts])
                        loss = sum(((y.float() - p[3]) ** 2).mean() for y, p in zip(preds, parts))
                    else:
                        d, o, g, a = parts[0]
                        loss = ((model(d, o, g).float() - a) ** 2).mean()
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()

            if device.startswith("cuda"):
                torch.cuda.reset_peak_memory_stats()
            calls, wall = timed(step, device, seconds)
            rows.append({"batch": "mixed (4 robots)" if mixed else "one robot", "precision": precision, "batch_size": per * len(joints),
                         "samples_per_second": calls * per * len(joints) / wall, **peak_memory(device)})
    return rows


def stage_env(device: str, counts: tuple[int, ...], robots: tuple[str, ...], seconds: float) -> list[dict[str, Any]]:
    from genbot.envs import EnvConfig, LocomotionEnv
    from genbot.generate.importer import import_robot
    from genbot.sim.warp import WarpSim

    rows = []
    for rid in robots:
        robot = import_robot(rid)
        for n in counts:
            env = LocomotionEnv(robot, EnvConfig(num_envs=n, backend="warp", device=device, fixed_curriculum=1.0))
            actions = torch.zeros(n, env.num_actions, device=env.device)
            steps, wall = timed(lambda: env.step(actions.normal_(0.0, 0.5)), device, seconds)
            raw = WarpSim(env.scene.model, n, device)
            raw_steps, raw_wall = timed(lambda: raw.step(env.cfg.decimation), device, seconds)
            env_rate, raw_rate = n * steps / wall, n * raw_steps / raw_wall
            rows.append({"robot": rid, "envs": n, "env_steps_per_second": env_rate, "raw_steps_per_second": raw_rate,
                         "env_over_raw": env_rate / raw_rate, **peak_memory(device)})
            del env, raw
    return rows


def stage_expert(device: str, seconds: float, envs: int | None, eval_envs: int) -> dict[str, Any]:
    from dataclasses import replace

    from genbot.experts.config import expert_config
    from genbot.experts.evaluate import evaluate
    from genbot.experts.policy import ExpertPolicy
    from genbot.experts.train import train_expert
    from genbot.generate.importer import import_robot

    cfg = expert_config("gpu")
    if envs is not None:
        cfg = replace(cfg, num_envs=envs)
    robot = import_robot("quadruped/8")
    with tempfile.TemporaryDirectory() as tmp:
        metrics = train_expert(robot, Path(tmp) / "run", cfg, iterations=10**6, backend="warp", device=device,
                               robot_source="quadruped/8", max_seconds=seconds)
        result = evaluate(ExpertPolicy(Path(tmp) / "run", device), robot, "quadruped/8", num_envs=eval_envs, backend="warp", device=device)
    return {"iterations": metrics["iterations"], "env_steps": metrics["env_steps"], "wall_seconds": metrics["wall_seconds"],
            "env_steps_per_second": metrics["env_steps"] / metrics["wall_seconds"], "mean_return": result.mean_return,
            "fall_fraction": result.fall_fraction, "num_envs": cfg.num_envs, "mixed_precision": cfg.uses_mixed_precision(device),
            **peak_memory(device)}


def missing(*modules: str) -> str | None:
    import importlib.util

    absent = [m for m in modules if importlib.util.find_spec(m) is None]
    return f"not installed: {', '.join(absent)}" if absent else None


def table(report: dict[str, Any]) -> str:
    lines = [f"GPU check on {report['device_name']} ({report['mode']})"]
    for name, result in report["stages"].items():
        if isinstance(result, str):
            lines.append(f"{name}: skipped ({result})")
            continue
        lines.append(f"{name}:")
        for row in result if isinstance(result, list) else [result]:
            lines.append("  " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()))
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiny", action="store_true", help="toy sizes on Warp's CPU device (a smoke run)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    parser.add_argument("--expert-seconds", type=float, default=240.0)
    parser.add_argument("--skip", default="", help="comma-separated stages to leave out: distill,env,expert")
    args = parser.parse_args()
    device = "cpu" if args.tiny else "cuda:0"
    if not args.tiny and not torch.cuda.is_available():
        raise SystemExit("gpu_check: no CUDA device (run with --tiny for the CPU smoke run)")
    skip = set(filter(None, args.skip.split(",")))
    report: dict[str, Any] = {
        "mode": "tiny, CPU" if args.tiny else "full",
        "device_name": torch.cuda.get_device_name(0) if device.startswith("cuda") else platform.processor() or "cpu",
        "torch": torch.__version__, "stages": {},
    }
    started = time.perf_counter()
    sim_missing = missing("mujoco", "warp", "mujoco_warp")
    plans = {
        "distill": (missing("mujoco"), lambda: stage_distill(device, 64 if args.tiny else 32768, 1.0 if args.tiny else 8.0)),
        "env": (sim_missing, lambda: stage_env(device, (4,) if args.tiny else (1024, 4096, 8192), ROBOTS[:1] if args.tiny else ROBOTS,
                                               0.5 if args.tiny else 6.0)),
        "expert": (sim_missing or missing("rsl_rl", "tensordict"),
                   lambda: stage_expert(device, 20.0 if args.tiny else args.expert_seconds, 8 if args.tiny else None, 4 if args.tiny else 256)),
    }
    for name, (reason, run) in plans.items():
        if name in skip:
            report["stages"][name] = "left out (--skip)"
        elif reason:
            report["stages"][name] = reason
        else:
            t0 = time.perf_counter()
            report["stages"][name] = run()
            report[f"{name}_seconds"] = time.perf_counter() - t0
        print(table({**report, "stages": {name: report["stages"][name]}}), end="", flush=True)
    report["total_seconds"] = time.perf_counter() - started
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "gpu_check_tiny" if args.tiny else "gpu_check"
    (args.out / f"{stem}.json").write_text(json.dumps(report, indent=1) + "\n")
    (args.out / f"{stem}.txt").write_text(table(report))
    print(f"total {report['total_seconds']:.0f} s -> {args.out / stem}.json")


if __name__ == "__main__":
    main()
