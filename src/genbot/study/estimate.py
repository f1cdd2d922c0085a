"""What a study plan costs before it runs (`genbot study PLAN --estimate`).

The work of each stage is counted from the plan itself: expert env steps (robots x iterations x
envs x steps per env), demonstration steps, distillation samples (our epoch is every training
sample `distill_repeat` times) and evaluation steps (an upper bound: every env runs its whole
episode). It is divided by a per-GPU rate: measured, from a `gpu_check.json` written by
`benchmarks/gpu_check.sh`, or else the paper's own anchors below. Experts, demonstrations and
evaluations spread over N GPUs; each student trains on one GPU, students side by side.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from genbot.distill.config import DistillConfig
from genbot.errors import GenbotError
from genbot.experts.config import PRESETS
from genbot.generate.variants import parse_id
from genbot.study.plan import Plan
from genbot.study.runner import eval_jobs, students

PAPER_EXPERT_STEPS_PER_S = 2e12 / (5 * 24 * 3600 * 160)
"""Sec. 4.1: "approximately 5 days on 160 NVIDIA RTX 4090/3090 GPUs, totaling over 2 trillion
simulation steps" -> 28.9k env steps/s per GPU, PPO included."""
PAPER_DISTILL_SAMPLES_PER_S = 5e9 / (7 * 24 * 3600)
"""Sec. 4.1: distillation "takes one week using a NVIDIA H100 GPU"; the released code's 80 epochs
see about 5e9 samples (about 2.5 passes over the 2e9 of App. D) -> 8.3k samples/s."""


@dataclass(frozen=True)
class Rates:
    expert_steps_per_s: float
    rollout_steps_per_s: float
    distill_samples_per_s: float
    source: str


def paper_rates() -> Rates:
    return Rates(PAPER_EXPERT_STEPS_PER_S, PAPER_EXPERT_STEPS_PER_S, PAPER_DISTILL_SAMPLES_PER_S,
                 "the paper's anchors (experts 5 days x 160 GPUs for 2e12 steps; distillation 1 week on one H100); "
                 "rollouts without updates at the expert rate, an upper bound on their cost")


def measured_rates(path: Path) -> Rates:
    """Rates from a GPU check: the expert stage's env steps/s (PPO included), the env stage's best
    4,096-env rate, and the paper-size URMA's best one-robot samples/s; paper anchors fill gaps."""
    try:
        report = json.loads(Path(path).read_text())
        stages = report["stages"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise GenbotError(f"--gpu-check {path}: not a gpu_check.json ({e})") from None
    if not isinstance(stages, dict):
        raise GenbotError(f"--gpu-check {path}: not a gpu_check.json (its stages are a {type(stages).__name__}, expected an object)")
    paper, used = paper_rates(), []

    def rate(stage: str, key: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise GenbotError(f"--gpu-check {path}: stage {stage}'s {key} is {value!r}, expected a positive number")
        return float(value)

    def pick(stage: str, key: str, keep=lambda row: True) -> float | None:
        rows = stages.get(stage)
        rows = [rows] if isinstance(rows, dict) else rows if isinstance(rows, list) else []
        values = [rate(stage, key, r[key]) for r in rows if isinstance(r, dict) and key in r and keep(r)]
        if values:
            used.append(stage)
        return max(values) if values else None

    expert = pick("expert", "env_steps_per_second")
    rollout = pick("env", "env_steps_per_second", lambda r: r.get("envs") == 4096)
    distill = pick("distill", "samples_per_second", lambda r: r.get("batch") == "one robot")
    return Rates(expert or paper.expert_steps_per_s, rollout or expert or paper.rollout_steps_per_s,
                 distill or paper.distill_samples_per_s,
                 f"{path} ({report.get('device_name', '?')}; measured: {', '.join(used) or 'nothing'}; the rest: the paper's anchors)")


def stage_work(plan: Plan) -> dict[str, Any]:
    """Env steps and samples per stage, and the largest single student's samples."""
    from genbot.distill.data import val_steps_for

    preset = PRESETS[plan.expert_preset]
    pool = students(plan)
    robots = sorted({r for s in pool.values() for r in s.robots})
    expert_steps = sum((plan.expert_iterations or preset.iterations_for(parse_id(r).robot_class))
                       * (plan.expert_envs or preset.num_envs) * preset.num_steps_per_env for r in robots)
    train_steps = plan.collect_steps - val_steps_for(plan.collect_steps, DistillConfig.val_steps)
    per_student = {s.name: plan.distill_epochs * plan.distill_repeat * len(s.robots) * train_steps
                   * max(1, round(s.data_fraction * plan.collect_envs)) for s in {s.name: s for s in pool.values()}.values()}
    return {
        "experts": len(robots), "expert_steps": expert_steps, "demo_steps": len(robots) * plan.collect_steps * plan.collect_envs,
        "students": len(per_student), "distill_samples": sum(per_student.values()), "largest_student_samples": max(per_student.values()),
        "evaluations": len(eval_jobs(plan, pool)), "eval_steps": len(eval_jobs(plan, pool)) * plan.eval_envs * plan.eval_steps,
    }


def estimate(plan: Plan, rates: Rates, gpus: int) -> dict[str, Any]:
    """GPU-hours per stage and the wall clock on `gpus` GPUs."""
    w = stage_work(plan)
    hours = {
        "experts": w["expert_steps"] / rates.expert_steps_per_s / 3600,
        "demonstrations": w["demo_steps"] / rates.rollout_steps_per_s / 3600,
        "distillation": w["distill_samples"] / rates.distill_samples_per_s / 3600,
        "evaluation": w["eval_steps"] / rates.rollout_steps_per_s / 3600,
    }
    longest_student = w["largest_student_samples"] / rates.distill_samples_per_s / 3600
    wall = {k: v / gpus for k, v in hours.items()}
    wall["distillation"] = max(hours["distillation"] / gpus, longest_student)
    return {"plan": plan.name, "gpus": gpus, "work": w, "gpu_hours": hours, "wall_hours": wall,
            "longest_student_hours": longest_student, "total_gpu_hours": sum(hours.values()),
            "total_wall_hours": sum(wall.values()), "rates": rates.__dict__}


def table(result: dict[str, Any]) -> str:
    w, r = result["work"], result["rates"]
    rows = [
        ("experts", f"{w['experts']} robots, {w['expert_steps']:.3g} env steps", f"{r['expert_steps_per_s']:,.0f} steps/s"),
        ("demonstrations", f"{w['demo_steps']:.3g} env steps", f"{r['rollout_steps_per_s']:,.0f} steps/s"),
        ("distillation", f"{w['students']} students, {w['distill_samples']:.3g} samples", f"{r['distill_samples_per_s']:,.0f} samples/s"),
        ("evaluation", f"{w['evaluations']} jobs, <= {w['eval_steps']:.3g} env steps", f"{r['rollout_steps_per_s']:,.0f} steps/s"),
    ]
    lines = [f"plan {result['plan']} on {result['gpus']} GPU(s)", f"{'stage':15s} {'work':46s} {'rate per GPU':20s} {'GPU-hours':>11s} {'wall hours':>11s}"]
    for (stage, work, rate), key in zip(rows, ("experts", "demonstrations", "distillation", "evaluation")):
        lines.append(f"{stage:15s} {work:46s} {rate:20s} {result['gpu_hours'][key]:11,.0f} {result['wall_hours'][key]:11,.1f}")
    lines.append(f"{'total':15s} {'':46s} {'':20s} {result['total_gpu_hours']:11,.0f} {result['total_wall_hours']:11,.1f}")
    lines.append(f"the largest student alone: {result['longest_student_hours']:,.0f} hours on one GPU")
    lines.append(f"rates: {r['source']}")
    return "\n".join(lines)
