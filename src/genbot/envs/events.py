"""Events that change the simulated state outside the physics (Table 1): the randomised start of an
episode, per-step resampling of the physical parameters, and pushes. Every range is scaled by the
env's curriculum coefficient c."""

from __future__ import annotations

import math

import torch

from genbot.envs.state import quat_from_euler
from genbot.envs.view import EnvView


def start_state(env: EnvView, ids: torch.Tensor) -> torch.Tensor:
    """Write a randomised start into the simulator for envs `ids`; returns the start joint velocities.

    Table 1's starting joint position *factor* scales the nominal angle (released-code note 3.8), so
    joints whose nominal angle is 0 start at 0. Measured on quadruped/8: drawing instead within
    +-0.5 x half the range (+-1.3 rad at the thigh) put a quarter of a trained expert's falls in the
    first 30 steps of an episode."""
    r, scene, sim, n = env.cfg.randomization, env.scene, env.sim, len(ids)
    c = env.curriculum[ids]
    u = env.uniform
    roll = u(n) * math.pi * r.start_orientation[1] * c
    pitch = u(n) * math.pi * r.start_orientation[1] * c
    yaw = u(n) * math.pi * c
    q = scene.nominal * (1 + u(n, scene.num_joints) * r.start_joint_position[1] * c[:, None])
    q = torch.maximum(torch.minimum(q, scene.soft_upper), scene.soft_lower)
    qd = (u(n, scene.num_joints) * r.start_joint_velocity[1] * scene.max_velocity * c[:, None]).clamp(-1, 1)
    qpos = torch.zeros(n, sim.qpos.shape[1], device=env.device)
    qvel = torch.zeros(n, sim.qvel.shape[1], device=env.device)
    qpos[:, 2] = scene.nominal_height + 0.01
    qpos[:, 3:7] = quat_from_euler(roll, pitch, yaw)
    qpos[:, scene.qpos_adr] = q
    qvel[:, 0:3] = u(n, 3) * r.start_linear_velocity[1] * c[:, None]
    qvel[:, 3:6] = u(n, 3) * r.start_angular_velocity[1] * c[:, None]
    qvel[:, scene.dof_adr] = qd
    sim_ids = ids.to(sim.device)
    sim.qpos[sim_ids] = qpos.to(sim.device, sim.qpos.dtype)
    sim.qvel[sim_ids] = qvel.to(sim.device, sim.qvel.dtype)
    return qd


def resample_parameters(env: EnvView) -> None:
    """Each env redraws its physical parameters with `resample_probability` this step."""
    ids = (env.rand(env.num_envs) < env.cfg.randomization.resample_probability).nonzero().flatten()
    env.dr.resample(ids, env.curriculum[ids])


def push(env: EnvView) -> torch.Tensor:
    """Add a random trunk velocity to each env with `push_probability`; the pushed envs' ids."""
    r, sim = env.cfg.randomization, env.sim
    ids = (env.rand(env.num_envs) < r.push_probability).nonzero().flatten()
    if len(ids) == 0:
        return ids
    kick = env.uniform(len(ids), 3) * r.push_velocity[1] * env.curriculum[ids, None]
    sim_ids = ids.to(sim.device)
    sim.qvel[sim_ids, 0:3] += kick.to(sim.device, sim.qvel.dtype)
    return ids
