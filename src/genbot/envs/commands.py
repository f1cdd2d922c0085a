"""Velocity commands (App. A): vx, vy and yaw rate uniform in [-1, 1], set to 0 below
`command_zero_below` and, each, with chance `command_zero_chance`; resampled at reset and with
`command_resample_probability` per control step."""

from __future__ import annotations

import torch

from genbot.envs.view import EnvView


def resample(env: EnvView, ids: torch.Tensor) -> None:
    if len(ids) == 0:
        return
    cfg = env.cfg
    cmd = env.uniform(len(ids), 3)
    cmd[cmd.abs() < cfg.command_zero_below] = 0.0
    cmd[env.rand(len(ids), 3) < cfg.command_zero_chance] = 0.0
    env.commands[ids] = cmd


def resample_some(env: EnvView) -> None:
    """Each env's command is redrawn with `command_resample_probability` this step."""
    resample(env, (env.rand(env.num_envs) < env.cfg.command_resample_probability).nonzero().flatten())
