"""Online distillation (DAgger): the student drives, the experts label the states it visits.

Offline cloning (`distill.train`, the paper's) fits the experts' own state distribution; a student
that drifts from it meets states nobody labelled and falls. Here every round rolls each training
robot's env out for `steps_per_round` steps, at the evaluation's curriculum 1, under a per-env
mix of policies: with probability beta the expert's action is executed, otherwise the student's
(beta falls linearly from 1 to 0 over `beta_rounds`; round 0 is therefore plain cloning data).
A warm start (`init`, a student from offline cloning) begins where cloning stopped: the early
student's falls, whose expert labels are large and erratic, are then mostly skipped, and with
`beta_rounds` 0 the student drives from the first round.
Every visited state is stored with the expert's action (its clipped mean, as in the demonstration
files) in a per-robot ring buffer that aggregates the rounds (DAgger's dataset aggregation,
bounded by `buffer_per_robot`), and the student takes `passes` x (new samples) gradient samples
from the buffers after each round: per-robot mini-batches (shared descriptors), `accumulation`
robots per optimizer step, AdamW with a cosine learning rate over all steps. rsl-rl's
DistillationRunner is the one-teacher reference; this one has one teacher per robot.

Output folder: `best.pt` (highest mean validation return, the same format as offline `best.pt`),
`latest.pt`, `progress.jsonl` (one row per round), `metrics.json`.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any, Callable

import torch
from torch import nn

from genbot import spec
from genbot.distill.config import DaggerConfig, DistillConfig
from genbot.distill.data import Batch
from genbot.distill.objective import adamw, window_loss
from genbot.envs import EnvConfig, LocomotionEnv
from genbot.errors import GenbotError
from genbot.experts.evaluate import evaluate
from genbot.generate.robot import RobotModel
from genbot.io import atomic_torch_save, atomic_write_json
from genbot.policy.config import BEST_CHECKPOINT, LATEST_CHECKPOINT
from genbot.policy.student import URMAPolicy, urma_from_checkpoint
from genbot.policy.urma import URMA


class _Ring:
    """A fixed-size FIFO of (joint_obs, general_obs, actions) for one robot."""

    def __init__(self, capacity: int, num_joints: int) -> None:
        self.joint_obs = torch.zeros(capacity, num_joints, spec.JOINT_OBS_DIM)
        self.general_obs = torch.zeros(capacity, spec.GENERAL_DIM)
        self.actions = torch.zeros(capacity, num_joints)
        self.capacity, self.size, self.head = capacity, 0, 0

    def add(self, joint_obs: torch.Tensor, general_obs: torch.Tensor, actions: torch.Tensor) -> None:
        n = len(actions)
        idx = (self.head + torch.arange(n)) % self.capacity
        self.joint_obs[idx], self.general_obs[idx], self.actions[idx] = joint_obs, general_obs, actions
        self.head, self.size = (self.head + n) % self.capacity, min(self.capacity, self.size + n)

    def sample(self, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        idx = torch.randint(self.size, (n,), generator=generator)
        return self.joint_obs[idx], self.general_obs[idx], self.actions[idx]


def _general(u: dict[str, torch.Tensor]) -> torch.Tensor:
    return spec.general_obs(u["general_obs"], u["general_constants"])


def dagger(
    robots: list[tuple[str, RobotModel]], experts: list, out: Path, cfg: DaggerConfig = DaggerConfig(),
    on_round: Callable[[dict[str, Any]], None] | None = None, init: Path | None = None,
) -> dict[str, Any]:
    """Distil `experts` (one Policy per robot, same order) into one URMA by DAgger, starting from
    the student in `init` (a URMA checkpoint or weights file of size `cfg.model`) where given; give
    the metrics."""
    if len(robots) != len(experts) or not robots:
        raise GenbotError("online distillation: give one expert per training robot")
    start = urma_from_checkpoint(init)[0] if init is not None else None
    if start is not None and start.cfg != cfg.model:
        raise GenbotError(f"online distillation: the warm start {init} is a {start.cfg} URMA, the schedule asks for {cfg.model}")
    out = Path(out)
    if (out / LATEST_CHECKPOINT).exists():
        raise GenbotError(f"{out}: holds a distillation run already; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    envs = [LocomotionEnv(robot, EnvConfig(num_envs=cfg.num_envs, seed=cfg.seed + 11 * i, fixed_curriculum=1.0))
            for i, (_, robot) in enumerate(robots)]
    rings = [_Ring(cfg.buffer_per_robot, env.num_actions) for env in envs]
    descriptors = [env.urma_observations()["joint_descriptors"] for env in envs]
    model = URMA(cfg.model)
    if start is not None:
        model.load_state_dict(start.state_dict())
    optimizer = adamw(model, cfg.learning_rate, cfg.weight_decay, DistillConfig.betas)  # offline cloning's
    new_per_round = cfg.num_envs * cfg.steps_per_round * len(robots)
    updates_per_round = max(1, round(cfg.passes * new_per_round / (cfg.batch_size * cfg.accumulation)))
    total_updates = updates_per_round * cfg.rounds
    names = [name for name, _ in robots]
    meta = {"robots": names, "config": cfg.to_dict(), "model_config": cfg.model.to_dict(), "method": "dagger",
            "warm_start": str(init) if init is not None else None}
    history: list[dict[str, Any]] = []
    best, step, began = -math.inf, 0, time.perf_counter()
    sample_seconds = train_seconds = 0.0
    for rnd in range(cfg.rounds):
        beta = max(0.0, 1.0 - rnd / cfg.beta_rounds) if cfg.beta_rounds > 0 else 0.0
        t0 = time.perf_counter()
        model.eval()
        for env, expert, ring, d in zip(envs, experts, rings, descriptors):
            use_expert = (torch.rand(cfg.num_envs, generator=gen) < beta)[:, None]
            for _ in range(cfg.steps_per_round):
                u = env.urma_observations()
                general = _general(u)
                label = expert.act(env)
                with torch.inference_mode():
                    own = model(d, u["joint_obs"], general) if beta < 1.0 else label
                ring.add(u["joint_obs"], general, label)
                env.step(torch.where(use_expert, label, own))
        t1 = time.perf_counter()
        model.train()
        losses = []
        for _ in range(updates_per_round):
            optimizer.zero_grad(set_to_none=True)
            chosen = torch.randperm(len(rings), generator=gen)[: cfg.accumulation].tolist()
            chosen += torch.randint(len(rings), (cfg.accumulation - len(chosen),), generator=gen).tolist()
            loss = window_loss(model, [Batch(descriptors[r], *rings[r].sample(cfg.batch_size, gen), None, r) for r in chosen])
            loss.backward()
            losses.append(float(loss.detach()))
            nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            lr = cfg.min_learning_rate + 0.5 * (cfg.learning_rate - cfg.min_learning_rate) * (1 + math.cos(math.pi * step / total_updates))
            for g in optimizer.param_groups:
                g["lr"] = lr
            optimizer.step()
            step += 1
        t2 = time.perf_counter()
        sample_seconds, train_seconds = sample_seconds + t1 - t0, train_seconds + t2 - t1
        row: dict[str, Any] = {"round": rnd, "beta": beta, "loss": sum(losses) / len(losses), "lr": lr,
                               "samples": sum(r.size for r in rings), "gradient_samples": step * cfg.batch_size * cfg.accumulation,
                               "sample_seconds": sample_seconds, "train_seconds": train_seconds,
                               "train_samples_per_second": updates_per_round * cfg.batch_size * cfg.accumulation / (t2 - t1)}
        last = rnd == cfg.rounds - 1
        state = {"model": model.state_dict(), "epoch": rnd, **meta}
        if last or (cfg.eval_every and (rnd + 1) % cfg.eval_every == 0):
            atomic_torch_save(out / LATEST_CHECKPOINT, {**state, "val_loss": row["loss"]})
            student = URMAPolicy(out / LATEST_CHECKPOINT)
            returns = [evaluate(student, robot, name, num_envs=cfg.eval_envs, seed=1000 + cfg.seed).mean_return for name, robot in robots]
            row["val_return"] = sum(returns) / len(returns)
            row["val_returns"] = dict(zip(names, returns))
            if row["val_return"] > best:
                best = row["val_return"]
                atomic_torch_save(out / BEST_CHECKPOINT, {**state, "val_loss": row["loss"], "val_return": best})
        row["wall_seconds"] = time.perf_counter() - began
        history.append(row)
        with open(out / "progress.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")
        if on_round is not None:
            on_round(row)
    metrics = {"method": "dagger", "robots": names, "rounds": cfg.rounds, "best_val_return": best, "history": history,
               "wall_seconds": time.perf_counter() - began, "sample_seconds": sample_seconds, "train_seconds": train_seconds}
    atomic_write_json(out / "metrics.json", metrics)
    return metrics
