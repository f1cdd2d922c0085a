"""Behaviour-cloning distillation of many experts into one URMA (paper App. C).

MSE between student and expert actions over real joints; AdamW (betas 0.9, 0.999) with a cosine
learning rate from 3e-4 to 0 over all optimizer steps; gradient-norm clipping at 5 (the paper's
text; the released code clipped by value). `per-robot` batches of 64 accumulate 8 mini-batches
per optimizer step (the loss is averaged over the 8, unlike the released code's sum; the 8 run as
one forward pass, `objective.window_loss`); `mixed` batches of 512 mix robots in one step, so both
modes see the same samples per optimizer step.

Output folder: `latest.pt` (every epoch, for resuming), `best.pt` (lowest mean per-robot
validation loss), `metrics.json`, `tb/`. Multi-process (torchrun, DistributedDataParallel; gloo
on CPU, nccl on GPUs): each rank takes every world-th slice and a world-th of every batch, so the
run takes the optimizer steps of one process (the same samples per step, the same schedule) on
`world` times the cores; rank 0 writes.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from genbot.cpu_threads import torch_threads
from genbot.distill.config import DistillConfig
from genbot.distill.data import SliceLoader, make_slices, open_robots
from genbot.distill.objective import adamw, masked_mse, perturb_description, window_loss
from genbot.errors import GenbotError
from genbot.io import atomic_torch_save, atomic_write_json, atomic_write_text, read_jsonl, read_torch
from genbot.policy.config import BEST_CHECKPOINT, LATEST_CHECKPOINT
from genbot.policy.urma import URMA


def _distributed() -> tuple[int, int]:
    if int(os.environ.get("WORLD_SIZE", "1")) > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    if torch.distributed.is_initialized():
        return torch.distributed.get_rank(), torch.distributed.get_world_size()
    return 0, 1


def evaluate_loss(model: nn.Module, loader: SliceLoader, device) -> dict[int, float]:
    """Mean validation loss per robot index."""
    sums: dict[int, list[float]] = {}
    model.eval()
    with torch.no_grad():
        for batch in loader:
            b = batch.to(device)
            if b.robot is not None:
                loss = masked_mse(model(b.d, b.joint_obs, b.general_obs), b.actions, None)
                sums.setdefault(b.robot, []).append(float(loss))
    model.train()
    return {k: sum(v) / len(v) for k, v in sums.items()}


def distill(
    files: list[Path], out: Path, cfg: DistillConfig, device: str = "cpu", resume: bool = False,
    on_step: Callable[[dict[str, Any]], None] | None = None, threads: int | None = 1,
) -> dict[str, Any]:
    """Train (or resume) a student on `files` into `out`; its metrics. On the CPU it runs on
    `threads` torch threads (None: the caller's). One by default: a study runs its students side
    by side, one per core, and one thread is the faster beside a busy neighbour; a lone paper-size
    student on an idle host trains faster on two (`genbot distill --threads auto`, `genbot.cpu_threads`)."""
    with torch_threads(device, threads):
        return _train(files, out, cfg, device, resume, on_step)


def _train(
    files: list[Path], out: Path, cfg: DistillConfig, device: str, resume: bool,
    on_step: Callable[[dict[str, Any]], None] | None,
) -> dict[str, Any]:
    from torch.utils.tensorboard import SummaryWriter

    rank, world = _distributed()
    torch.manual_seed(cfg.seed)
    robots = open_robots(files)
    train_slices = make_slices(robots, "train", cfg.slice_steps, cfg.slice_envs, cfg.val_steps, cfg.env_fraction)[rank::world]
    val_slices = make_slices(robots, "val", cfg.slice_steps, cfg.slice_envs, cfg.val_steps)
    batch_size = cfg.loader_batch()
    if batch_size % world:
        raise GenbotError(f"distill: a batch of {batch_size} samples does not split evenly over {world} processes")
    train = SliceLoader(robots, train_slices, cfg.mode, batch_size // world, cfg.buffer_slices, cfg.repeat, cfg.seed + rank)
    # Validation always per robot (so losses are per robot) and in a fixed order.
    val = SliceLoader(robots, val_slices, "per-robot", 256, cfg.buffer_slices, 1, 0, shuffle=False)
    model = URMA(cfg.model).to(device)
    net: nn.Module = model
    if world > 1:
        net = nn.parallel.DistributedDataParallel(model, find_unused_parameters=True)  # log-std head is BC-unused
    optimizer = adamw(model, cfg.learning_rate, cfg.weight_decay, cfg.betas)
    batches_per_epoch = train.num_batches()
    if world > 1:  # every rank runs the same number of backward passes (DDP synchronises each)
        n = torch.tensor([batches_per_epoch])
        torch.distributed.all_reduce(n, op=torch.distributed.ReduceOp.MIN)
        batches_per_epoch = int(n)
    updates_per_epoch = max(1, batches_per_epoch // cfg.steps_per_update())
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=cfg.epochs * updates_per_epoch)
    start_epoch, best = 0, float("inf")
    latest = out / LATEST_CHECKPOINT
    if latest.exists() and not resume:
        raise GenbotError(f"{out}: holds a distillation run already; pass --resume to continue it or choose another --out")
    if resume and latest.exists():
        state = read_torch(latest, "--resume", device)
        try:
            model.load_state_dict(state["model"])
            optimizer.load_state_dict(state["optimizer"])
            scheduler.load_state_dict(state["scheduler"])
            start_epoch, best = state["epoch"] + 1, state["best_val"]
        except Exception as e:  # truncated, foreign or another model's checkpoint: one line, nothing written
            raise GenbotError(f"--resume {latest}: not a readable checkpoint of this distillation ({str(e).splitlines()[0][:160]})") from None
    out.mkdir(parents=True, exist_ok=True)
    writer = SummaryWriter(str(out / "tb"), purge_step=start_epoch) if rank == 0 else None
    meta = {"robots": [r.robot for r in robots], "config": asdict(cfg), "model_config": cfg.model.to_dict()}
    history = [row for row in read_jsonl(out / "progress.jsonl") if row["epoch"] < start_epoch]
    if rank == 0:
        atomic_write_text(out / "progress.jsonl", "".join(json.dumps(row) + "\n" for row in history))
    step = start_epoch * updates_per_epoch
    noise = torch.Generator()
    for epoch in range(start_epoch, cfg.epochs):
        # every random stream restarts from (seed, rank, epoch): a resumed run trains as an unbroken one
        train.set_epoch(epoch)
        noise.manual_seed(int(np.random.SeedSequence((cfg.seed, rank, epoch)).generate_state(1)[0]))
        t0, losses, window = time.perf_counter(), [], []
        samples = 0
        for i, batch in enumerate(train):
            if i >= batches_per_epoch:
                break
            window.append(perturb_description(batch.to(device), cfg.description_noise, noise))
            if len(window) < cfg.steps_per_update():  # an epoch's last, incomplete window is not trained on
                continue
            loss = window_loss(net, window)
            if not torch.isfinite(loss):
                train.close()
                val.close()
                kept = f"; {latest} holds epoch {start_epoch + len(history) - 1}" if latest.exists() else ""
                raise GenbotError(f"distill: non-finite loss at epoch {epoch}, update {step} (check the data with genbot validate-data){kept}")
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            optimizer.step()
            if step < cfg.epochs * updates_per_epoch:
                scheduler.step()
            losses.append(float(loss.detach()))
            samples += sum(len(b) for b in window)
            step, window = step + 1, []
            if on_step is not None:
                on_step({"epoch": epoch, "step": step, "loss": losses[-1]})
        train_seconds = time.perf_counter() - t0
        per_robot = evaluate_loss(model, val, device)
        val_loss = sum(per_robot.values()) / max(1, len(per_robot))
        row = {"epoch": epoch, "train_loss": sum(losses) / max(1, len(losses)), "val_loss": val_loss, "samples": samples * world,
               "updates": len(losses), "train_seconds": train_seconds, "samples_per_second": samples * world / train_seconds,
               "lr": scheduler.get_last_lr()[0], "threads": torch.get_num_threads()}
        history.append(row)
        if rank == 0:
            for k in ("train_loss", "val_loss", "samples_per_second", "lr"):
                writer.add_scalar(f"distill/{k}", row[k], epoch)
            for k, v in per_robot.items():
                writer.add_scalar(f"val_robot/{robots[k].robot}", v, epoch)
            if val_loss < best:
                best = val_loss
                atomic_torch_save(out / BEST_CHECKPOINT, {"model": model.state_dict(), "epoch": epoch, "val_loss": val_loss, **meta})
            atomic_torch_save(latest, {"model": model.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
                           "epoch": epoch, "best_val": best, **meta})
            with open(out / "progress.jsonl", "a") as f:
                f.write(json.dumps(row) + "\n")
    train.close()
    val.close()
    # what the student cost, for a study's bill (a resumed run's earlier epochs included where their rows have it)
    cost = {k: sum(row.get(k, 0) for row in history) for k in ("samples", "train_seconds")}
    metrics = {"epochs": cfg.epochs, "best_val_loss": best if best < float("inf") else None, "history": history,
               "robots": [r.robot for r in robots], "mode": cfg.mode, **cost}
    if rank == 0:
        writer.close()
        atomic_write_json(out / "metrics.json", metrics)
    return metrics
