"""The policies' observations on the contract (genbot.spec): the actor's noisy, dropped-out view
(Table 1's noise and dropout, scaled by c) with its URMA split, and the critic's clean,
privileged view (contacts, air time, trunk velocity and height)."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from genbot import spec
from genbot.envs.view import EnvView


def observe(env: EnvView) -> TensorDict:
    """Both observation groups of the current state; also sets the env's URMA view
    (`urma_joint_obs` o_j [N, J, 3], `urma_general_obs` the varying part of o_g [N, 9])."""
    r, s, scene, n, u = env.cfg.randomization, env.state, env.scene, env.num_envs, env.uniform
    c = env.curriculum[:, None]
    j = scene.num_joints
    q = s["q"] + u(n, j) * r.joint_position_noise * c
    qd = s["qd"] + u(n, j) * r.joint_velocity_noise * c
    keep = (env.rand(n, j) >= r.joint_dropout_chance * c).float()  # dropped joints read 0
    ang_vel = s["ang_vel"] + u(n, 3) * r.angular_velocity_noise * c
    gravity = s["gravity"] + u(n, 3) * r.gravity_noise * c
    joint_pos = keep * spec.joint_position(q, scene.nominal)
    joint_vel = keep * spec.joint_velocity(qd)
    prev_action = spec.previous_action(env.actions)
    env.urma_joint_obs = spec.joint_obs(joint_pos, joint_vel, prev_action)
    env.urma_general_obs = spec.general_varying(spec.angular_velocity(ang_vel), env.commands, gravity)
    actor = torch.cat([joint_pos, joint_vel, prev_action, env.urma_general_obs], 1)
    return TensorDict({"actor": actor, "critic": critic(env, prev_action)}, batch_size=[n], device=env.device)


def critic(env: EnvView, prev_action: torch.Tensor) -> torch.Tensor:
    s, scene = env.state, env.scene
    parts = [
        spec.joint_position(s["q"], scene.nominal), spec.joint_velocity(s["qd"]), prev_action,
        spec.general_varying(spec.angular_velocity(s["ang_vel"]), env.commands, s["gravity"]),
        s["contact"].float() * 2 - 1, (env.air_time / spec.AIR_SCALE - 1).clamp(-1, 1),
        (s["lin_vel"] / spec.LIN_VEL_SCALE).clamp(-1, 1), (s["height"] - 1).clamp(-1, 1)[:, None],
    ]
    if env.cfg.critic_randomization:
        parts.append(env.dr.draws())
    return torch.cat(parts, 1)
