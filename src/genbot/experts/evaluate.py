"""The paper's evaluation protocol (released-code note 5.8, without its quirks).

Curriculum coefficient 1 for every env (full randomisation, noise, pushes, full penalties) with
parameters randomised from the first step; N parallel envs; each env's undiscounted return is
summed until its first termination or time-out (at most 1000 steps = at most 60, or 90 for
humanoids); the robot's score is the mean over envs. Works for any `Policy`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

import torch

from genbot.envs import EnvConfig, LocomotionEnv, rewards
from genbot.envs.config import RandomizationConfig
from genbot.envs.curriculum import xy_tracking_error
from genbot.experts.policy import Policy
from genbot.experts.protocol import EvalProtocol
from genbot.experts.run_config import policy_env_config
from genbot.generate.robot import RobotModel


@dataclass
class Evaluation:
    robot: str
    num_envs: int
    mean_return: float
    std_return: float
    mean_length: float
    fall_fraction: float
    xy_tracking_error: float
    pair_airborne: list[float]
    """Per left/right foot pair, the share of steps with both feet in the air: a gait signature
    (a trot keeps one foot of each pair down; a bound lifts a pair together, which T15 penalises)."""
    terms: dict[str, float]
    returns: list[float]
    config: dict[str, Any] = field(default_factory=dict)
    """The env config the evaluation ran (the protocol applied to the run's own)."""

    def summary(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k not in ("returns", "config")}


def evaluate(
    policy: Policy, robot: RobotModel, name: str, num_envs: int = EvalProtocol.num_envs, backend: str = "cpu",
    device: str = "cpu", seed: int = EvalProtocol.seed, max_speed: float | None = None,
    randomization: RandomizationConfig | None = None, env_config: EnvConfig | None = None,
    max_steps: int = EvalProtocol.max_steps,
) -> Evaluation:
    """Under the protocol, on top of `env_config` (default: the policy's own run config where it
    records one, else the paper's MDP). `randomization` replaces the ranges (diagnostics: which
    randomisation costs what)."""
    base = policy_env_config(policy, env_config)
    if randomization is not None:
        base = replace(base, randomization=randomization)
    cfg = EvalProtocol(num_envs=num_envs, seed=seed, max_steps=max_steps).apply(base, backend, device)
    env = LocomotionEnv(robot, cfg)
    n = num_envs
    total, length = torch.zeros(n), torch.zeros(n)
    error = torch.zeros(n)
    fell = torch.zeros(n, dtype=torch.bool)
    active = torch.ones(n, dtype=torch.bool)
    terms: dict[str, torch.Tensor] = {}
    airborne, stepped_on = torch.zeros(len(env.scene.foot_pairs)), 0.0
    for _ in range(env.max_episode_length):
        if max_speed is not None:
            env.commands.clamp_(-max_speed, max_speed)
        actions = policy.act(env)
        _, reward, done, extras = env.step(actions)
        reward, done = reward.cpu(), done.cpu()
        total += reward * active
        length += active.float()
        error += xy_tracking_error(env.commands, env.trunk_linear_velocity).cpu() * active
        for key, value in extras["log"].items():
            if key.startswith("/reward/"):
                terms[key[8:]] = terms.get(key[8:], 0.0) + float(value)
        fell |= done & ~extras["time_outs"].cpu() & active
        running = active & ~done  # the envs that stepped on; a done env's contacts are already reset
        airborne += (rewards.pairs_airborne(env.last_contact.cpu(), env.scene.foot_pairs) & running[:, None]).sum(0)
        stepped_on += float(running.sum())
        active &= ~done
        if not active.any():
            break
    return Evaluation(
        robot=name, num_envs=n, mean_return=float(total.mean()), std_return=float(total.std()),
        mean_length=float(length.mean()), fall_fraction=float(fell.float().mean()),
        xy_tracking_error=float((error / length.clamp(min=1)).mean()),
        pair_airborne=(airborne / max(stepped_on, 1.0)).tolist(),
        terms={k: v for k, v in terms.items()}, returns=total.tolist(), config=asdict(cfg),
    )
