"""The curriculum coefficient c (App. A): per env, one step up after an episode that ran to its
time-out with a mean xy tracking error below the threshold, one step down otherwise, in [0, 1].
c scales the penalties and every randomisation range."""

from __future__ import annotations

import torch

from genbot.envs.view import EnvView


def xy_tracking_error(commands: torch.Tensor, lin_vel: torch.Tensor, cap: float | None = None) -> torch.Tensor:
    """Per-env mean over x and y of |command - trunk velocity| (m/s), optionally capped."""
    error = (commands[:, :2] - lin_vel[:, :2]).abs()
    return (error if cap is None else error.clamp(max=cap)).mean(1)


def episode_tracking_error(env: EnvView, ids: torch.Tensor) -> torch.Tensor:
    """Mean xy tracking error (m/s) over the steps each env's current episode has run."""
    return env.tracking_error_sum[ids] / env.episode_steps[ids].clamp(min=1).float()


def update(env: EnvView, done_ids: torch.Tensor, truncated: torch.Tensor) -> None:
    cfg = env.cfg
    if cfg.fixed_curriculum is not None or len(done_ids) == 0:
        return
    good = truncated[done_ids] & (episode_tracking_error(env, done_ids) < cfg.curriculum_tracking_threshold)
    step = torch.where(good, cfg.curriculum_step, -cfg.curriculum_step)
    env.curriculum[done_ids] = (env.curriculum[done_ids] + step).clamp(0.0, 1.0)
