"""What one distillation step optimises and with what: the masked MSE over real joints, the loss of
an accumulation window computed in one pass, and the optimizer."""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

from genbot import spec
from genbot.distill.data import Batch, MixedBatch


def masked_mse(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    if mask is None:
        return ((pred - target) ** 2).mean()
    m = mask.to(pred.dtype)
    return (((pred - target) ** 2) * m).sum() / m.sum().clamp(min=1)


def batch_loss(net: nn.Module, b: Batch | MixedBatch) -> torch.Tensor:
    """The MSE over a batch's real joints: one robot's batch, or a mixed batch's per-robot parts
    (their squared errors summed and divided by all their joints, as a padded, masked batch would)."""
    if isinstance(b, MixedBatch):
        preds = net([p.d for p in b.parts], [p.joint_obs for p in b.parts], [p.general_obs for p in b.parts])
        return sum(((y - p.actions) ** 2).sum() for y, p in zip(preds, b.parts)) / sum(p.actions.numel() for p in b.parts)
    return masked_mse(net(b.d, b.joint_obs, b.general_obs, b.mask), b.actions, b.mask)


def window_loss(net: nn.Module, window: Sequence[Batch | MixedBatch]) -> torch.Tensor:
    """The loss of one optimizer step: one batch's (a mixed batch), or the mean of its one-robot
    mini-batches' losses, as accumulating their gradients would give (the paper's per-robot
    accumulation of 8). Those run as the segments of one forward pass (`URMA.forward_segments`),
    one segment per robot: one core pass over all their rows instead of 8 small ones, the same
    gradient to float rounding."""
    if len(window) == 1:
        return batch_loss(net, window[0])
    robots = list(dict.fromkeys(b.robot for b in window))
    parts = [[b for b in window if b.robot == r] for r in robots]
    preds = net([p[0].d for p in parts], [torch.cat([b.joint_obs for b in p]) for p in parts],
                [torch.cat([b.general_obs for b in p]) for p in parts])
    rows = [y.split([len(b) for b in p]) for y, p in zip(preds, parts)]
    return sum(masked_mse(y, b.actions, None) for r, p in zip(rows, parts) for y, b in zip(r, p)) / len(window)


def perturb_description(b: Batch | MixedBatch, sigma: float, generator: torch.Generator) -> Batch | MixedBatch:
    """`b` with each robot's description scaled by (1 + sigma * N(0, 1)) per number: one draw per
    robot part, shared by the part's rows (a robot's descriptors and constants are the same in all
    of its states), the proprioception, command and actions untouched. sigma 0 gives `b` itself."""
    if sigma == 0:
        return b
    if isinstance(b, MixedBatch):
        return MixedBatch([perturb_description(p, sigma, generator) for p in b.parts])

    def scale(*shape: int) -> torch.Tensor:
        return 1 + sigma * torch.randn(shape, generator=generator).to(b.d.device)

    k = spec.GENERAL_VARYING_DIM
    constants = b.general_obs[:, k:] * scale(b.general_obs.shape[1] - k)
    return Batch(b.d * scale(*b.d.shape), b.joint_obs, torch.cat([b.general_obs[:, :k], constants], dim=1), b.actions, b.mask, b.robot)


def adamw(model: nn.Module, learning_rate: float, weight_decay: float, betas: tuple[float, float]) -> torch.optim.AdamW:
    """AdamW with the fused kernel (one pass over all parameters instead of a few per tensor:
    1.9 ms of a 10 ms step saved on the paper-size URMA, benchmarks/distill.py); the same update."""
    return torch.optim.AdamW(model.parameters(), lr=learning_rate, betas=betas, weight_decay=weight_decay, fused=True)
