"""Domain randomisation (paper Table 1), per env and scaled by each env's curriculum coefficient c.

Ranges grow with c from zero (or from their midpoint when not zero-centred) to the table's values.
Physics parameters are resampled for a random 0.2 % of envs every control step; at construction
every env is sampled once at its own c (so an evaluation at c = 1 starts fully randomised, unlike
the released code, whose evaluation envs began at c = 0 values).

Friction and restitution are the robot's material, as in the paper's simulator (Isaac Lab), whose
ground has friction 1 and restitution 0 and whose contacts take the *average* of the two materials
(released-code note 3.1). MuJoCo combines geoms by maximum, so we write the averaged contact value into the
geoms and into the floor's explicit contact pairs (scene.py), which take it as is:
friction (1 + f)/2 in [0.525, 1.5] at c = 1 (drawing f itself would put the robot on near-ice,
0.05, that the paper never simulated), restitution e/2. MuJoCo has one sliding friction
coefficient, so the static-friction range drives it. Contact restitution maps to the contact
damping ratio (1 - 0.5 e: ratios below 0.5 made MuJoCo unstable at our gains) and grows from 0,
not from its midpoint: a half-bouncy floor at c = 0 would make the easiest stage the bounciest.
"""

from __future__ import annotations

import torch

from genbot.envs.config import RandomizationConfig
from genbot.envs.scene import Scene
from genbot.generate.mjcf import FLOOR_FRICTION
from genbot.sim.base import BatchedSim

GROUND_FRICTION, GROUND_RESTITUTION = FLOOR_FRICTION[0], 0.0
"""The ground's material (the floor the generator writes); a contact averages it with the robot's."""


def from_low(lo_hi: tuple[float, float], c: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Uniform on [lo, lo + c*(hi - lo)], with u ~ U(-1, 1)."""
    lo, hi = lo_hi
    return lo + c * (hi - lo) * (u + 1) / 2


def around_midpoint(lo_hi: tuple[float, float], c: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Uniform on [mid - c*half, mid + c*half], with u ~ U(-1, 1)."""
    lo, hi = lo_hi
    return (lo + hi) / 2 + c * (hi - lo) / 2 * u


class DomainRandomization:
    def __init__(self, cfg: RandomizationConfig, scene: Scene, sim: BatchedSim, generator: torch.Generator, device) -> None:
        self.cfg, self.scene, self.sim, self.gen, self.device = cfg, scene, sim, generator, device
        n, j = sim.num_envs, scene.num_joints
        ones = torch.ones(n, j, device=device)
        self.motor_strength, self.p_factor, self.d_factor = ones.clone(), ones.clone(), ones.clone()
        self.joint_offset = torch.zeros(n, j, device=device)
        self.delayed = torch.zeros(n, dtype=torch.bool, device=device)
        self.friction, self.restitution = torch.full((n,), GROUND_FRICTION, device=device), torch.zeros(n, device=device)
        self.added_mass, self.gravity_z = torch.zeros(n, device=device), torch.full((n,), -9.81, device=device)
        model = scene.model
        self.base_mass = float(model.body_mass[scene.trunk])
        self.base_inertia = torch.as_tensor(model.body_inertia[scene.trunk], device=device)

    def _u(self, *shape: int) -> torch.Tensor:
        return torch.rand(*shape, generator=self.gen, device=self.device) * 2 - 1

    def resample(self, env_ids: torch.Tensor, c: torch.Tensor) -> None:
        """Draw new physics parameters for `env_ids` at their curriculum coefficients `c`."""
        if len(env_ids) == 0:
            return
        cfg, n, j = self.cfg, len(env_ids), self.scene.num_joints
        cj = c[:, None]
        self.delayed[env_ids] = torch.rand(n, generator=self.gen, device=self.device) < cfg.action_delay_chance * c
        self.motor_strength[env_ids] = around_midpoint(cfg.motor_strength, cj, self._u(n, j))
        self.p_factor[env_ids] = around_midpoint(cfg.p_gain_factor, cj, self._u(n, j))
        self.d_factor[env_ids] = around_midpoint(cfg.d_gain_factor, cj, self._u(n, j))
        self.joint_offset[env_ids] = around_midpoint(cfg.joint_offset, cj, self._u(n, j))

        sim, scene = self.sim, self.scene
        ids = env_ids.to(sim.device)
        self.added_mass[env_ids] = around_midpoint(cfg.added_mass, c, self._u(n)).clamp(min=-0.5 * self.base_mass)
        mass = self.base_mass + self.added_mass[env_ids]
        sim.param("body_mass")[ids, scene.trunk] = mass.to(sim.device, sim.qpos.dtype)
        ratio = (mass / self.base_mass)[:, None]
        sim.param("body_inertia")[ids, scene.trunk] = (self.base_inertia * ratio).to(sim.device, sim.qpos.dtype)
        dofs = scene.dof_adr.to(sim.device)
        frictionloss = around_midpoint(cfg.joint_friction, cj, self._u(n, j)).to(sim.device, sim.qpos.dtype)
        armature = around_midpoint(cfg.joint_armature, cj, self._u(n, j)).to(sim.device, sim.qpos.dtype)
        sim.param("dof_frictionloss")[ids[:, None], dofs] = frictionloss
        sim.param("dof_armature")[ids[:, None], dofs] = armature
        self.friction[env_ids] = (around_midpoint(cfg.static_friction, c, self._u(n)) + GROUND_FRICTION) / 2
        friction = self.friction[env_ids, None].to(sim.device, sim.qpos.dtype)
        self.restitution[env_ids] = (from_low(cfg.restitution, c, self._u(n)) + GROUND_RESTITUTION) / 2
        restitution = self.restitution[env_ids]
        damping_ratio = (1.0 - 0.5 * restitution)[:, None].to(sim.device, sim.qpos.dtype)  # e = 0: critically damped
        sim.param("geom_friction")[ids, :, 0] = friction  # dynamic contacts (self-collisions) mix these
        sim.param("geom_solref")[ids, :, 1] = damping_ratio
        if sim.model.npair:  # the floor's contacts (scene.py) take their pair's values, both sliding directions
            sim.param("pair_friction")[ids, :, :2] = friction[:, :, None]
            sim.param("pair_solref")[ids, :, 1] = damping_ratio
        self.gravity_z[env_ids] = around_midpoint(cfg.gravity_z, c, self._u(n))
        sim.param("opt.gravity")[ids, 2] = self.gravity_z[env_ids].to(sim.device, sim.qpos.dtype)

    def draws(self) -> torch.Tensor:
        """The current draws as one roughly unit-scaled row per env, [N, 3J + 5]: the critic's
        privileged view (EnvConfig.critic_randomization). Gains enter as the factors the PD law
        applies (motor strength times the P or D factor), centred on 1."""
        per_env = torch.stack(
            [self.friction - 1, 2 * self.restitution, self.added_mass / 2, self.gravity_z + 9.81, self.delayed.float()], 1
        )
        offset = self.joint_offset / max(abs(self.cfg.joint_offset[0]), abs(self.cfg.joint_offset[1]), 1e-6)
        return torch.cat([self.motor_strength * self.p_factor - 1, self.motor_strength * self.d_factor - 1, offset, per_env], 1)
