"""The velocity-tracking locomotion MDP of the paper (App. A), batched in torch: one robot, N copies.

One `step` = one 50 Hz control step: actions -> PD targets (with action delay, the software
joint-limit layer and randomised gains written into the servos) -> `decimation` physics steps
-> state -> rewards, terminations -> curriculum and resets -> randomisation -> observations.
Implements rsl-rl-lib's VecEnv: observation groups `actor` and `critic`, `time_outs` in extras.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict

from genbot.envs import rewards
from genbot.envs.config import EnvConfig
from genbot.envs.randomization import DomainRandomization
from genbot.envs.scene import Scene, build_scene
from genbot import spec
from genbot.generate.robot import RobotModel
from genbot.sim import make_sim

try:  # rsl-rl is the consumer; the env does not need it to run
    from rsl_rl.env import VecEnv
except ImportError:  # pragma: no cover
    VecEnv = object


def quat_rotate_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate world vectors v [N, ..., 3] into the frames of quaternions q [N, 4] (w, x, y, z)."""
    w, xyz = q[:, :1], q[:, 1:]
    while w.dim() < v.dim():
        w, xyz = w[:, None], xyz[:, None]
    t = 2.0 * torch.cross(xyz.expand_as(v), v, dim=-1)
    return v - w * t + torch.cross(xyz.expand_as(v), t, dim=-1)


def quat_from_euler(roll: torch.Tensor, pitch: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    cr, sr, cp, sp, cy, sy = (f(a / 2) for a in (roll, pitch, yaw) for f in (torch.cos, torch.sin))
    return torch.stack(
        [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], 1
    )


def xy_tracking_error(commands: torch.Tensor, lin_vel: torch.Tensor, cap: float | None = None) -> torch.Tensor:
    """Per-env mean over x and y of |command - trunk velocity| (m/s), optionally capped."""
    error = (commands[:, :2] - lin_vel[:, :2]).abs()
    return (error if cap is None else error.clamp(max=cap)).mean(1)


class LocomotionEnv(VecEnv):
    def __init__(self, robot: RobotModel, cfg: EnvConfig = EnvConfig()) -> None:
        self.cfg = cfg
        self.device = torch.device(cfg.device)
        self.num_envs = cfg.num_envs
        self.scene: Scene = build_scene(robot, self.device, cfg.floor_pairs)
        self.scene.model.opt.timestep = cfg.physics_dt
        self.robot_class = robot.description.robot_class
        self.sim = make_sim(self.scene.model, cfg.num_envs, cfg.backend, cfg.device)
        self.gen = torch.Generator(device=self.device)
        self.gen.manual_seed(cfg.seed)
        n, j, f = cfg.num_envs, self.scene.num_joints, len(self.scene.feet)
        self.num_actions = j
        self.max_episode_length = cfg.episode_length
        self.action_scale = robot.description.action_scale
        self._kp = torch.full((self.scene.num_joints,), robot.description.kp, device=self.device)
        self._kd = torch.full((self.scene.num_joints,), robot.description.kd, device=self.device)
        self.coefficients = rewards.coefficients(cfg.reward_preset, self.robot_class, cfg.reward_overrides)
        self._unscaled_terms = rewards.unscaled_terms(cfg.full_weight_penalties)
        self.dt = cfg.control_dt
        zeros = lambda *s, **k: torch.zeros(*s, device=self.device, **k)  # noqa: E731
        self.episode_length_buf = zeros(n, dtype=torch.long)  # the time-out clock
        self.episode_steps = zeros(n, dtype=torch.long)  # steps actually run since the last reset
        self.curriculum = torch.full((n,), cfg.fixed_curriculum if cfg.fixed_curriculum is not None else 0.0, device=self.device)
        self.commands = zeros(n, 3)
        self.actions, self.last_actions, self.last_last_actions = zeros(n, j), zeros(n, j), zeros(n, j)
        self.last_qd = zeros(n, j)
        self.air_time, self.last_contact = zeros(n, f), zeros(n, f, dtype=torch.bool)
        self.tracking_error_sum = zeros(n)
        self.episode_return, self.episode_terms = zeros(n), {k: zeros(n) for k in rewards.TERMS}
        self.nonfinite_resets = 0
        self._down = torch.tensor([0.0, 0.0, -1.0], device=self.device).expand(n, 3)
        self.dr = DomainRandomization(cfg.randomization, self.scene, self.sim, self.gen, self.device)
        all_ids = torch.arange(n, device=self.device)
        self.dr.resample(all_ids, self.curriculum)
        self._resample_commands(all_ids)
        self._reset(all_ids)
        self._state = self._read_state()
        self._obs = self._observations()

    # ---------------------------------------------------------------- helpers
    def _rand(self, *shape: int) -> torch.Tensor:
        return torch.rand(*shape, generator=self.gen, device=self.device)

    def _u(self, *shape: int) -> torch.Tensor:
        return self._rand(*shape) * 2 - 1

    def _resample_commands(self, ids: torch.Tensor) -> None:
        if len(ids) == 0:
            return
        cmd = self._u(len(ids), 3)
        cmd[cmd.abs() < self.cfg.command_zero_below] = 0.0
        cmd[self._rand(len(ids), 3) < self.cfg.command_zero_chance] = 0.0
        self.commands[ids] = cmd

    def _sim_get(self, tensor: torch.Tensor) -> torch.Tensor:
        return tensor.to(self.device, torch.float32)

    # ---------------------------------------------------------------- reset
    def _reset(self, ids: torch.Tensor) -> None:
        if len(ids) == 0:
            return
        r, scene, n = self.cfg.randomization, self.scene, len(ids)
        c = self.curriculum[ids]
        roll = self._u(n) * math.pi * r.start_orientation[1] * c
        pitch = self._u(n) * math.pi * r.start_orientation[1] * c
        yaw = self._u(n) * math.pi * c
        # Table 1's starting joint position *factor* scales the nominal angle (released-code note 3.8), so joints
        # whose nominal angle is 0 start at 0. Measured on quadruped/8: drawing instead within
        # +-0.5 x half the range (+-1.3 rad at the thigh) put a quarter of a trained expert's
        # falls in the first 30 steps of an episode.
        q = scene.nominal * (1 + self._u(n, scene.num_joints) * r.start_joint_position[1] * c[:, None])
        q = torch.maximum(torch.minimum(q, scene.soft_upper), scene.soft_lower)
        qd = (self._u(n, scene.num_joints) * r.start_joint_velocity[1] * scene.max_velocity * c[:, None]).clamp(-1, 1)
        qpos = torch.zeros(n, self.sim.qpos.shape[1], device=self.device)
        qvel = torch.zeros(n, self.sim.qvel.shape[1], device=self.device)
        qpos[:, 2] = scene.nominal_height + 0.01
        qpos[:, 3:7] = quat_from_euler(roll, pitch, yaw)
        qpos[:, scene.qpos_adr] = q
        qvel[:, 0:3] = self._u(n, 3) * r.start_linear_velocity[1] * c[:, None]
        qvel[:, 3:6] = self._u(n, 3) * r.start_angular_velocity[1] * c[:, None]
        qvel[:, scene.dof_adr] = qd
        sim_ids = ids.to(self.sim.device)
        self.sim.qpos[sim_ids] = qpos.to(self.sim.device, self.sim.qpos.dtype)
        self.sim.qvel[sim_ids] = qvel.to(self.sim.device, self.sim.qvel.dtype)
        for buf in (self.actions, self.last_actions, self.last_last_actions, self.air_time):
            buf[ids] = 0.0
        self.last_qd[ids] = qd
        self.last_contact[ids] = False
        self.episode_length_buf[ids] = 0
        self.episode_steps[ids] = 0
        self.tracking_error_sum[ids] = 0.0
        self.episode_return[ids] = 0.0
        for v in self.episode_terms.values():
            v[ids] = 0.0
        self._resample_commands(ids)
        self.sim.forward(sim_ids)

    def stagger_episodes(self) -> None:
        """Start each env's time-out clock at a random step in [0, episode_length), as rsl-rl's
        `learn(init_at_random_ep_len=True)` does in the released training (released-code note 3.10), so the
        envs do not all time out, and climb the curriculum, in the same iteration. The first
        episode is then shorter; its tracking error is averaged over the steps it ran."""
        high = self.max_episode_length
        self.episode_length_buf[:] = torch.randint(0, high, (self.num_envs,), generator=self.gen, device=self.device)

    def reset(self) -> tuple[TensorDict, dict]:
        ids = torch.arange(self.num_envs, device=self.device)
        self._reset(ids)
        self._state = self._read_state()
        self._obs = self._observations()
        return self._obs, {}

    # ---------------------------------------------------------------- state
    def _read_state(self) -> dict[str, torch.Tensor]:
        sim, scene = self.sim, self.scene
        qpos, qvel = self._sim_get(sim.qpos), self._sim_get(sim.qvel)
        quat = qpos[:, 3:7]
        sensors = self._sim_get(sim.sensordata)
        nb = len(scene.contact_bodies)
        blocks = sensors[:, scene.contact_sensor_adr : scene.contact_sensor_adr + 4 * nb].reshape(-1, nb, 4)
        touching = (blocks[..., 0] > 0) & (blocks[..., 1:].norm(dim=-1) > 1.0)  # [N, B], > 1 N as released
        feet = blocks[:, scene.foot_slots]
        foot_force = feet[..., 1:].norm(dim=-1)
        contact = touching[:, scene.foot_slots]
        nonfoot = touching.clone()
        nonfoot[:, scene.foot_slots] = False
        gravity = quat_rotate_inverse(quat, self._down)
        xpos = self._sim_get(sim.xpos)
        feet_local = quat_rotate_inverse(quat, xpos[:, scene.feet] - xpos[:, scene.trunk : scene.trunk + 1])
        return {
            "qpos": qpos,
            "q": qpos[:, scene.qpos_adr],
            "qd": qvel[:, scene.dof_adr],
            "height": qpos[:, 2],
            "lin_vel": quat_rotate_inverse(quat, qvel[:, 0:3]),
            "ang_vel": qvel[:, 3:6],  # the free joint's angular velocity is already in the body frame
            "gravity": gravity,
            "roll_pitch": torch.stack([torch.atan2(gravity[:, 1], -gravity[:, 2]), torch.asin((-gravity[:, 0]).clamp(-1, 1))], 1),
            "torque": self._sim_get(sim.actuator_force),
            "foot_force": foot_force,
            "contact": contact,
            "nonfoot_contact": nonfoot.any(1),
            "self_contact": sensors[:, scene.self_sensor_adr] > 0,
            "feet_y": feet_local[..., 1],
        }

    # ---------------------------------------------------------------- step
    def _apply_actions(self, actions: torch.Tensor) -> None:
        scene, dr = self.scene, self.dr
        self.last_last_actions[:] = self.last_actions
        self.last_actions[:] = self.actions
        self.actions[:] = spec.clip_actions(actions.to(self.device))
        delay = dr.delayed & (self._rand(self.num_envs) < 0.5)  # delayed envs lag 0 or 1 step at random
        applied = torch.where(delay[:, None], self.last_actions, self.actions)
        target, kp, kd = spec.apply_joint_limits(
            self._state["q"], spec.joint_targets(scene.nominal, self.action_scale, applied), scene.soft_lower, scene.soft_upper,
            scene.restricted, self._kp, self._kd,
        )
        kp = kp * dr.p_factor * dr.motor_strength
        kd = kd * dr.d_factor * dr.motor_strength
        sim = self.sim
        dtype = sim.qpos.dtype
        gain, bias = sim.param("actuator_gainprm"), sim.param("actuator_biasprm")
        gain[:, :, 0] = kp.to(sim.device, dtype)
        bias[:, :, 1] = (-kp).to(sim.device, dtype)
        bias[:, :, 2] = (-kd).to(sim.device, dtype)
        sim.ctrl[:] = (target + dr.joint_offset).to(sim.device, dtype)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        cfg = self.cfg
        self._apply_actions(actions)
        self.sim.step(cfg.decimation)
        self.episode_length_buf += 1
        self.episode_steps += 1
        s = self._read_state()
        bad = self.sim.nonfinite().to(self.device)

        first_contact = s["contact"] & ~self.last_contact
        self.air_time += self.dt
        last_air_time = self.air_time.clone()
        self.air_time[s["contact"]] = 0.0
        self.last_contact = s["contact"]
        step_state = rewards.StepState(
            command=self.commands, lin_vel=s["lin_vel"], ang_vel=s["ang_vel"], roll_pitch=s["roll_pitch"],
            q=s["q"], qd=s["qd"], qdd=(s["qd"] - self.last_qd) / self.dt, torque=s["torque"],
            action=self.actions, last_action=self.last_actions, last_last_action=self.last_last_actions,
            height=s["height"], first_contact=first_contact, last_air_time=last_air_time, contact=s["contact"],
            airborne_pairs=rewards.pairs_airborne(s["contact"], self.scene.foot_pairs),
            feet_y=s["feet_y"], foot_force=s["foot_force"], self_contact=s["self_contact"],
            nominal=self.scene.nominal, soft_lower=self.scene.soft_lower, soft_upper=self.scene.soft_upper,
            max_velocity=self.scene.max_velocity, nominal_height=self.scene.nominal_height,
            feet_y_target=self.scene.feet_y_target, foot_pairs=self.scene.foot_pairs,
        )
        self.last_qd = s["qd"]
        reward, terms = self._reward(step_state)
        reward = torch.where(bad, torch.zeros_like(reward), reward)
        self.episode_return += reward
        self.tracking_error_sum += xy_tracking_error(self.commands, s["lin_vel"], cap=2.0)

        terminated = s["nonfoot_contact"] | bad
        if self.robot_class == "humanoid":
            terminated |= s["height"] < cfg.humanoid_height_termination * self.scene.nominal_height
        truncated = (self.episode_length_buf >= self.max_episode_length) & ~terminated
        dones = terminated | truncated
        done_ids = dones.nonzero().flatten()
        extras = {"time_outs": truncated, "log": self._log(terms, done_ids, truncated, bad, step_state.airborne_pairs)}
        self.nonfinite_resets += int(bad.sum())
        self._update_curriculum(done_ids, truncated)
        self._reset(done_ids)
        pushed = self._randomize_step()
        if len(done_ids) or pushed:  # the state changed after the physics step: read it again
            s = self._read_state()
        self._state = s
        self._obs = self._observations()
        return self._obs, reward, dones, extras

    def _reward(self, s: rewards.StepState) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        total = torch.zeros(self.num_envs, device=self.device)
        terms = {}
        for name, fn in rewards.TERMS.items():
            coef = self.coefficients[name]
            if coef == 0.0:
                continue
            value = coef * fn(s) * self.dt
            if name not in self._unscaled_terms:
                value = value * self.curriculum
            terms[name] = value
            total += value
        return total.clamp(min=0.0), terms

    def _episode_tracking_error(self, ids: torch.Tensor) -> torch.Tensor:
        """Mean xy tracking error (m/s) over the steps each env's current episode has run."""
        return self.tracking_error_sum[ids] / self.episode_steps[ids].clamp(min=1).float()

    def _update_curriculum(self, done_ids: torch.Tensor, truncated: torch.Tensor) -> None:
        if self.cfg.fixed_curriculum is not None or len(done_ids) == 0:
            return
        good = truncated[done_ids] & (self._episode_tracking_error(done_ids) < self.cfg.curriculum_tracking_threshold)
        step = torch.where(good, self.cfg.curriculum_step, -self.cfg.curriculum_step)
        self.curriculum[done_ids] = (self.curriculum[done_ids] + step).clamp(0.0, 1.0)

    def _randomize_step(self) -> bool:
        """Per-step parameter resampling, command resampling and pushes; True if any env was pushed."""
        r, n, c = self.cfg.randomization, self.num_envs, self.curriculum
        ids = (self._rand(n) < r.resample_probability).nonzero().flatten()
        self.dr.resample(ids, c[ids])
        self._resample_commands((self._rand(n) < self.cfg.command_resample_probability).nonzero().flatten())
        push = (self._rand(n) < r.push_probability).nonzero().flatten()
        if len(push):
            kick = self._u(len(push), 3) * r.push_velocity[1] * c[push, None]
            sim_ids = push.to(self.sim.device)
            self.sim.qvel[sim_ids, 0:3] += kick.to(self.sim.device, self.sim.qvel.dtype)
        return bool(len(push))

    def _log(self, terms, done_ids, truncated, bad, airborne_pairs) -> dict[str, float]:
        for name, value in terms.items():
            self.episode_terms[name] += value
        log = {f"/reward/{k}": float(v.mean()) for k, v in terms.items()}
        shares = airborne_pairs.float().mean(0)  # the gait, at any curriculum (T15's logged value is scaled by c)
        log.update({f"/gait/pair_airborne_{i}": float(v) for i, v in enumerate(shares)})
        log["/env/curriculum"] = float(self.curriculum.mean())
        log["/env/nonfinite_resets"] = float(bad.sum())
        if len(done_ids):
            length = self.episode_steps[done_ids].float()
            log["/episode/return"] = float(self.episode_return[done_ids].mean())
            log["/episode/length"] = float(length.mean())
            log["/episode/timeout_fraction"] = float(truncated[done_ids].float().mean())
            log["/episode/xy_tracking_error"] = float(self._episode_tracking_error(done_ids).mean())
            for name, value in self.episode_terms.items():
                if name in terms:
                    log[f"/episode_reward/{name}"] = float(value[done_ids].mean())
        return log

    # ---------------------------------------------------------------- observations
    def _observations(self) -> TensorDict:
        r, s, scene, n = self.cfg.randomization, self._state, self.scene, self.num_envs
        c = self.curriculum[:, None]
        j = scene.num_joints
        q = s["q"] + self._u(n, j) * r.joint_position_noise * c
        qd = s["qd"] + self._u(n, j) * r.joint_velocity_noise * c
        keep = (self._rand(n, j) >= r.joint_dropout_chance * c).float()  # dropped joints read 0
        ang_vel = s["ang_vel"] + self._u(n, 3) * r.angular_velocity_noise * c
        gravity = s["gravity"] + self._u(n, 3) * r.gravity_noise * c
        joint_pos = keep * spec.joint_position(q, scene.nominal)
        joint_vel = keep * spec.joint_velocity(qd)
        prev_action = spec.previous_action(self.actions)
        ang = spec.angular_velocity(ang_vel)
        self.urma_joint_obs = spec.joint_obs(joint_pos, joint_vel, prev_action)  # o_j [N, J, 3]
        self.urma_general_obs = spec.general_varying(ang, self.commands, gravity)  # varying part of o_g [N, 9]
        actor = torch.cat([joint_pos, joint_vel, prev_action, self.urma_general_obs], 1)
        critic_parts = [
            spec.joint_position(s["q"], scene.nominal), spec.joint_velocity(s["qd"]), prev_action,
            spec.general_varying(spec.angular_velocity(s["ang_vel"]), self.commands, s["gravity"]),
            s["contact"].float() * 2 - 1, (self.air_time / spec.AIR_SCALE - 1).clamp(-1, 1),
            (s["lin_vel"] / spec.LIN_VEL_SCALE).clamp(-1, 1), (s["height"] - 1).clamp(-1, 1)[:, None],
        ]
        if self.cfg.critic_randomization:
            critic_parts.append(self.dr.draws())
        return TensorDict({"actor": actor, "critic": torch.cat(critic_parts, 1)}, batch_size=[n], device=self.device)

    @property
    def state(self) -> dict[str, torch.Tensor]:
        """The current state as the rewards see it (q, qd, torque, height, contacts, ...): read it, never write it."""
        return self._state

    @property
    def trunk_linear_velocity(self) -> torch.Tensor:
        """Trunk linear velocity in the trunk frame at the current state, [N, 3]."""
        return self._state["lin_vel"]

    def get_observations(self) -> TensorDict:
        return self._obs

    def urma_observations(self) -> dict[str, torch.Tensor]:
        """The URMA view of the current (noisy) state: o_j, varying and constant o_g, d_j."""
        return {
            "joint_obs": self.urma_joint_obs,
            "general_obs": self.urma_general_obs,
            "general_constants": self.scene.general_constants,
            "joint_descriptors": self.scene.joint_descriptors,
        }
