"""When an episode ends (App. A): a body other than a foot touches anything, the physics went
non-finite, a humanoid's trunk sank below a fraction of its nominal height, or the time-out."""

from __future__ import annotations

import torch

from genbot.envs.view import EnvView


def terminated(env: EnvView, s: dict[str, torch.Tensor], nonfinite: torch.Tensor) -> torch.Tensor:
    done = s["nonfoot_contact"] | nonfinite
    if env.robot_class == "humanoid":
        done |= s["height"] < env.cfg.humanoid_height_termination * env.scene.nominal_height
    return done


def time_out(env: EnvView, terminated: torch.Tensor) -> torch.Tensor:
    """Truncated, not failed: the episode's clock ran out and nothing else ended it."""
    return (env.episode_length_buf >= env.max_episode_length) & ~terminated
