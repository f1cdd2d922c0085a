"""Train one PPO expert (rsl-rl-lib) on one robot: checkpoints, resume, TensorBoard, metrics.

The PPO algorithm, its networks and storage are rsl-rl's (`OnPolicyRunner` builds them); this
module only drives the rollout/update loop so that it can show a progress bar, log the env's
per-term rewards and curriculum, checkpoint atomically (including the per-env curriculum, so a
resumed run continues where it stopped) and save the finished work on Ctrl-C.

Run folder: `config.json`, `checkpoints/model_<it>.pt`, `latest.pt`, `tb/` (TensorBoard),
`progress.jsonl` (one line per iteration), `metrics.json` (written when training completes).
"""

from __future__ import annotations

import contextlib
import io
import json
import signal
import threading
import time
from contextlib import contextmanager, redirect_stdout
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, Callable, Iterator

import torch

from genbot.envs import EnvConfig, LocomotionEnv
from genbot.errors import GenbotError
from genbot.experts.config import ExpertConfig
from genbot.generate.robot import RobotModel
from genbot.host import machine_line, project_commit
from genbot.io import atomic_torch_save, atomic_write_json, atomic_write_text, read_json, read_jsonl, read_torch
from genbot.tasks import STOP_SIGNAL, note_stop, stop_requested

LATEST = "latest.pt"


def make_runner(env: LocomotionEnv, cfg: ExpertConfig, device: str, verbose: bool = False):
    from rsl_rl.runners import OnPolicyRunner

    quiet = redirect_stdout(io.StringIO()) if not verbose else contextlib.nullcontext()
    with quiet:  # rsl-rl prints both networks; config.json records them
        runner = OnPolicyRunner(env, cfg.rsl_rl(device), log_dir=None, device=device)
    if cfg.orthogonal_init:
        orthogonal_init(runner.alg.actor.mlp, output_gain=0.01)
        orthogonal_init(runner.alg.critic.mlp, output_gain=1.0)
    return runner


@torch.no_grad()
def orthogonal_init(mlp: torch.nn.Module, output_gain: float) -> None:
    """The released PPO's initialisation (released-code note 4), which rsl-rl-lib 5.5.1 does not apply: every
    linear layer after the first orthogonal with gain sqrt(2), the output layer with `output_gain`,
    biases zero. PyTorch's default gives the hidden layers weights about 2.5x smaller (std 0.026
    and 0.036 against 0.063 and 0.088 for [512, 256, 128]); the 0.01 output gain starts the action
    mean at ~0.002, the nominal pose, for every observation."""
    linears = [m for m in mlp.modules() if isinstance(m, torch.nn.Linear)]
    for i, layer in enumerate(linears[1:], start=1):
        torch.nn.init.orthogonal_(layer.weight, gain=output_gain if i == len(linears) - 1 else 2**0.5)
        torch.nn.init.zeros_(layer.bias)


def rollout_precision(cfg: ExpertConfig, device: str) -> torch.autocast:
    """The precision the update recomputes the policy in, for the rollout's policy and value passes.

    rsl-rl's bf16 update compares its log-probabilities with the ones stored at rollout; computed in
    float32 there, they differ by bf16 rounding alone, which for a trained quadruped/8 expert (action
    std 0.17) reads as a KL of 0.002 (a fifth of the 0.01 target) and importance ratios 6.7 % (rms)
    off 1 before any gradient step. In the same precision the distributions agree exactly (bf16
    matmuls give identical values at rollout and mini-batch sizes: KL 0, ratios within 0.7 % of 1).
    Only the networks run under it, never the env.
    """
    return torch.autocast(torch.device(device).type, dtype=torch.bfloat16, enabled=cfg.uses_mixed_precision(device))


def rollout(alg, env: LocomotionEnv, obs, cfg: ExpertConfig, device: str) -> tuple[Any, dict[str, list[float]]]:
    """One PPO rollout into rsl-rl's storage (then its returns and advantages); gives the next
    observations and the env's per-step logs."""
    precision = rollout_precision(cfg, device)
    logs: dict[str, list[float]] = {}
    with torch.inference_mode():
        for _ in range(cfg.num_steps_per_env):
            with precision:
                actions = alg.act(obs)
            obs, rewards, dones, extras = env.step(actions)
            alg.process_env_step(obs, rewards, dones, extras)
            for key, value in extras["log"].items():
                logs.setdefault(key, []).append(float(value))
        with precision:
            alg.compute_returns(obs)
    return obs, logs


def precision_segments(out: Path, start: int, bf16: bool) -> dict[str, str]:
    """The precision each stretch of a run trained in, keyed by its first iteration ({"0": "float32",
    "1000": "bf16"}): `--precision auto` resolves per host, so a run resumed elsewhere may change it.
    Stretches before `start` come from the run's earlier config.json; a run from before this record
    (2026-12-22) has no entry for its first stretch."""
    previous = read_json(out / "config.json").get("precision") if start and (out / "config.json").is_file() else None
    segments = {k: v for k, v in (previous or {}).items() if int(k) < start}
    here = "bf16" if bf16 else "float32"
    if not segments or list(segments.values())[-1] != here:
        segments[str(start)] = here
    return segments


def save_checkpoint(path: Path, runner, env: LocomotionEnv, iteration: int, extra: dict[str, Any]) -> None:
    state = runner.alg.save()
    state.update(iter=iteration, curriculum=env.curriculum.cpu(), infos=extra)
    atomic_torch_save(path, state)


def truncate_progress(path: Path, iterations: int) -> None:
    """Keep the progress rows of the first `iterations` iterations: a run killed between checkpoints
    resumes from the last one and would otherwise log the lost iterations twice."""
    if path.is_file():
        rows = [row for row in read_jsonl(path) if row.get("iteration", iterations) < iterations]
        atomic_write_text(path, "".join(json.dumps(row) + "\n" for row in rows))


@contextmanager
def deferred_interrupt() -> Iterator[Callable[[], bool]]:
    """Ctrl-C (SIGINT) or SIGTERM sets a flag that the loop reads between iterations, so what is saved
    is always a finished iteration; a second Ctrl-C interrupts at once (nothing more is saved). A
    gracefully stopping pool's STOP_SIGNAL, or its stop requested before training began, sets the
    flag only: it may come on top of the Ctrl-C a terminal sent the whole process group."""
    hits: list[int] = [STOP_SIGNAL] if stop_requested() else []

    def handler(signum, frame) -> None:
        hits.append(signum)
        note_stop()  # in a graceful run_tasks' process: no job after this one
        if sum(h != STOP_SIGNAL for h in hits) > 1:
            raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():  # signals reach the main thread only
        yield lambda: False
        return
    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM, STOP_SIGNAL)}
    try:
        yield lambda: bool(hits)
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def load_checkpoint(path: Path, map_location: str = "cpu") -> dict[str, Any]:
    return read_torch(path, "checkpoint", map_location)


def train_expert(
    robot: RobotModel,
    out: Path,
    cfg: ExpertConfig,
    iterations: int | None = None,
    backend: str = "cpu",
    device: str = "cpu",
    resume: bool = False,
    robot_source: str | None = None,
    on_iteration: Callable[[dict[str, Any]], None] | None = None,
    max_seconds: float | None = None,
    verbose: bool = False,
    env_config: EnvConfig | None = None,
) -> dict[str, Any]:
    """Train (or resume) and return the final metrics; checkpoints land in `out`.

    `max_seconds` bounds the wall clock: training stops after the iteration that crosses it,
    with a final checkpoint, and the metrics record how far it got.
    """
    from torch.utils.tensorboard import SummaryWriter

    desc = robot.description
    total = iterations if iterations is not None else cfg.iterations_for(desc.robot_class)
    env_cfg = replace(env_config or EnvConfig(), num_envs=cfg.num_envs, backend=backend, device=device, seed=cfg.seed,
                      curriculum_step=cfg.curriculum_step, full_weight_penalties=tuple(cfg.full_weight_penalties),
                      critic_randomization=cfg.critic_randomization)
    latest = out / LATEST
    if latest.exists() and not resume:
        raise GenbotError(f"{out}: holds a training run already; pass --resume to continue it or choose another --out")
    torch.manual_seed(cfg.seed)
    env = LocomotionEnv(robot, env_cfg)
    runner = make_runner(env, cfg, device, verbose)
    start = 0
    # A finished run asked to go on: its wall time so far counts, and a run rebuilt from the zoo
    # (`zoo.restore_run`, no progress rows before it) keeps its earlier training seconds.
    earlier = read_json(out / "metrics.json") if resume and (out / "metrics.json").is_file() else {}
    earlier_seconds = float(earlier.get("wall_seconds", 0.0))
    restored = {k: earlier[k] for k in ("train_seconds_restored", "restored_from") if k in earlier}
    if resume and latest.exists():
        state = load_checkpoint(latest, device)
        start = int(state["iter"]) + 1
        if start >= total and (out / "metrics.json").is_file():
            raise GenbotError(f"{out}: trained {start} iterations already; --iterations {total} asks for no more")
        runner.alg.load(state, None, True)
        env.curriculum[:] = state["curriculum"].to(env.device)
    if cfg.random_initial_episode_length:
        env.stagger_episodes()
    out.mkdir(parents=True, exist_ok=True)
    truncate_progress(out / "progress.jsonl", start)
    atomic_write_json(
        out / "config.json",
        {"robot": robot_source or desc.name, "robot_class": desc.robot_class, "expert": cfg.to_dict(),
         "env": asdict(env_cfg), "iterations": total,
         "backend": backend, "device": device, "precision": precision_segments(out, start, cfg.uses_mixed_precision(device)),
         "machine": machine_line(), "commit": project_commit()},
    )
    writer = SummaryWriter(str(out / "tb"), purge_step=start)
    alg = runner.alg
    obs = env.get_observations().to(device)
    alg.train_mode()
    steps_per_iter = cfg.num_envs * cfg.num_steps_per_env
    info = {"robot": robot_source or desc.name, "robot_class": desc.robot_class, "num_joints": desc.num_joints,
            "train_cfg": cfg.rsl_rl(device)}
    returns: list[float] = []
    it = start - 1
    began = time.monotonic()
    with deferred_interrupt() as interrupted:
        for it in range(start, total):
            if interrupted() or (max_seconds is not None and time.monotonic() - began > max_seconds):
                it -= 1
                if it >= start:
                    save_checkpoint(out / "checkpoints" / f"model_{it + 1}.pt", runner, env, it, info)
                    save_checkpoint(latest, runner, env, it, info)
                if interrupted():
                    writer.close()
                    raise KeyboardInterrupt
                break
            t0 = time.perf_counter()
            obs, logs = rollout(alg, env, obs, cfg, device)
            t1 = time.perf_counter()
            losses = alg.update()
            t2 = time.perf_counter()
            row = {k: sum(v) / len(v) for k, v in logs.items()}
            row.update({f"/loss/{k}": float(v) for k, v in losses.items()})
            row.update(
                {"iteration": it, "/perf/steps_per_second": steps_per_iter / (t2 - t0), "/perf/collect_s": t1 - t0,
                 "/perf/update_s": t2 - t1, "/policy/learning_rate": float(alg.learning_rate),
                 "/policy/action_std": float(alg.get_policy().output_std.detach().mean())}
            )
            if "/episode/return" in row:
                returns.append(row["/episode/return"])
            for key, value in row.items():
                if key != "iteration":
                    writer.add_scalar(key.lstrip("/"), value, it)
            with open(out / "progress.jsonl", "a") as f:
                f.write(json.dumps(row) + "\n")
            if on_iteration is not None:
                on_iteration(row)
            if (it + 1) % cfg.save_interval == 0 or it + 1 == total:
                save_checkpoint(out / "checkpoints" / f"model_{it + 1}.pt", runner, env, it, info)
                save_checkpoint(latest, runner, env, it, info)
    writer.close()
    metrics = {
        "robot": robot_source or desc.name,
        "iterations": it + 1,
        "resumed_at": start,
        "env_steps": (it + 1) * steps_per_iter,
        "wall_seconds": earlier_seconds + time.monotonic() - began,
        "final_train_return": returns[-1] if returns else None,
        "final_curriculum": float(env.curriculum.mean()),
        **restored,
    }
    atomic_write_json(out / "metrics.json", metrics)
    return metrics


def training_complete(out: Path, iterations: int | None = None) -> bool:
    """A finished run has metrics.json (written last) and its latest checkpoint, and at least
    `iterations` iterations where that is given (a run asked to go on is not finished)."""
    if not (out / "metrics.json").is_file() or not (out / LATEST).is_file():
        return False
    try:
        done = read_json(out / "metrics.json").get("iterations", 0)
    except GenbotError:
        return False
    return iterations is None or done >= iterations
