"""Benchmark: does a distilled student reproduce its experts, and at what cost? (issue 25, stage 0)

For the given experts (zoo ids or run folders), in one run:
- the ceiling: each expert on its own robot under the paper's protocol (256 envs, seed 1);
- offline cloning (the paper's method): `collect` STEPS x ENVS demonstrations per robot once, then
  one `distill` per value of EPOCHS (an epoch is `repeat` = 3 passes over the training slices);
- online distillation (DAgger, `genbot.distill.online`): ROUNDS rounds, from scratch or, with
  `--dagger-init-epochs E`, warm-started from the E-epoch offline student (its collection and
  cloning counted in its cost) with the student driving from the first round;
each student evaluated on the experts' own robots under the same protocol; prints wall seconds
per training robot (collection included), the mean return and the ratio to the experts' mean.
Target: >= 0.8x at <= 300 s of 2-core compute per training robot.
Run: .venv/bin/python benchmarks/distill_gate.py zoo:expert/quadruped/0011 [--model cpu]
[--offline-epochs 3 5] [--dagger-rounds 30] [--dagger-init-epochs 2] [--skip offline|dagger]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import genbot  # noqa: F401  (sets OMP_WAIT_POLICY=PASSIVE, as the CLI runs: before torch loads OpenMP)
import torch

from genbot.data.demos import collect
from genbot.data.config import CollectConfig
from genbot.distill.online import dagger
from genbot.distill.config import DaggerConfig
from genbot.distill.train import distill
from genbot.distill.config import DistillConfig
from genbot.experts.evaluate import evaluate
from genbot.generate.importer import import_robot
from genbot.host import machine_line
from genbot.policy.student import URMAPolicy
from genbot.policy.config import URMA_PRESETS
from genbot.zoo import load_policy


def score(policy, robots) -> list[float]:
    return [evaluate(policy, robot, name, num_envs=256, seed=1).mean_return for name, robot in robots]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experts", nargs="+")
    parser.add_argument("--model", default="cpu", choices=tuple(URMA_PRESETS))
    parser.add_argument("--offline-steps", type=int, default=600)
    parser.add_argument("--offline-envs", type=int, default=256)
    parser.add_argument("--offline-epochs", type=int, nargs="+", default=[3])
    parser.add_argument("--offline-lr", type=float, default=1e-3)
    parser.add_argument("--dagger-rounds", type=int, default=30)
    parser.add_argument("--dagger-steps", type=int, default=50)
    parser.add_argument("--dagger-passes", type=float, default=4.0)
    parser.add_argument("--dagger-lr", type=float, default=1e-3)
    parser.add_argument("--dagger-init-epochs", type=int, default=0, help="warm-start DAgger from this many epochs of offline cloning (0: cold)")
    parser.add_argument("--skip", choices=("offline", "dagger"))
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    experts = [load_policy(e) for e in args.experts]
    robots = [(e.robot, import_robot(e.robot)) for e in experts]
    print(machine_line(), f"torch threads {torch.get_num_threads()}, student {args.model}")
    score_all = [score(expert, [robot])[0] for expert, robot in zip(experts, robots)]
    ceiling = sum(score_all) / len(score_all)
    print(f"experts on their own robots: {', '.join(f'{n} {s:.2f}' for (n, _), s in zip(robots, score_all))} (mean {ceiling:.2f})")
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        offline: dict = {}  # epochs -> row (with the student's checkpoint); "collect_s" -> the collection's seconds
        demos: list[Path] = []

        def clone(epochs: int) -> dict:
            if not demos:  # one collection for every offline student
                t0 = time.perf_counter()
                demos.extend(collect(e, robot, tmp / f"demo_{i}.h5", CollectConfig(steps=args.offline_steps, num_envs=args.offline_envs), name)
                             for i, (e, (name, robot)) in enumerate(zip(experts, robots)))
                offline["collect_s"] = time.perf_counter() - t0
            if epochs not in offline:
                t1 = time.perf_counter()
                cfg = DistillConfig(mode="mixed", epochs=epochs, learning_rate=args.offline_lr, model=URMA_PRESETS[args.model],
                                    buffer_slices=64)
                metrics = distill(demos, tmp / f"offline{epochs}", cfg)
                t2 = time.perf_counter()
                returns = score(URMAPolicy(tmp / f"offline{epochs}" / "best.pt"), robots)
                samples = sum(r["samples_per_second"] for r in metrics["history"]) / len(metrics["history"])
                offline[epochs] = {"method": f"offline {args.offline_steps}x{args.offline_envs}, {epochs} epochs", "returns": returns,
                                   "collect_s": offline["collect_s"], "train_s": t2 - t1, "train_samples_per_second": samples,
                                   "val_loss": metrics["best_val_loss"], "student": tmp / f"offline{epochs}" / "best.pt"}
            return offline[epochs]

        if args.skip != "offline":
            rows += [dict(clone(e)) for e in dict.fromkeys(args.offline_epochs)]
        if args.skip != "dagger":
            init = clone(args.dagger_init_epochs) if args.dagger_init_epochs else None
            t0 = time.perf_counter()
            cfg = DaggerConfig(rounds=args.dagger_rounds, steps_per_round=args.dagger_steps, passes=args.dagger_passes,
                               beta_rounds=0 if init else DaggerConfig.beta_rounds, learning_rate=args.dagger_lr,
                               model=URMA_PRESETS[args.model], eval_every=max(1, args.dagger_rounds // 3))
            metrics = dagger(robots, experts, tmp / "dagger", cfg, init=init["student"] if init else None)
            t1 = time.perf_counter()
            returns = score(URMAPolicy(tmp / "dagger" / "best.pt"), robots)
            last = metrics["history"][-1]
            warm = f", warm from {args.dagger_init_epochs} offline epochs" if init else ""
            rows.append({"method": f"dagger {args.dagger_rounds} rounds x {args.dagger_steps} steps, passes {args.dagger_passes:g}{warm}",
                         "returns": returns, "collect_s": metrics["sample_seconds"] + (init["collect_s"] if init else 0.0),
                         "clone_s": init["train_s"] if init else 0.0, "train_s": t1 - t0 - metrics["sample_seconds"],
                         "train_samples_per_second": last["train_samples_per_second"], "val_loss": last["loss"]})
    n = len(robots)
    print(f"{'method':70s} {'s/robot':>8s} {'return':>7s} {'x expert':>9s} {'train samples/s':>16s}")
    for r in rows:
        mean = sum(r["returns"]) / n
        r.update(mean_return=mean, ratio=mean / ceiling, seconds_per_robot=(r["collect_s"] + r.get("clone_s", 0.0) + r["train_s"]) / n)
        print(f"{r['method']:70s} {r['seconds_per_robot']:8.0f} {mean:7.2f} {r['ratio']:9.2f} {r['train_samples_per_second']:16.0f}")
    for r in rows:
        r.pop("student", None)
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine_line(), "experts": args.experts, "expert_returns": score_all,
                                               "model": args.model, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
