"""The velocity-tracking locomotion MDP of the paper (App. A), batched in torch: one robot, N copies.

One `step` = one 50 Hz control step: actions -> PD targets (with action delay, the software
joint-limit layer and randomised gains written into the servos) -> `decimation` physics steps
-> state -> rewards, terminations -> curriculum and resets -> events -> observations.
This class keeps the order; each part is a module of term functions over the env: `state`,
`rewards`, `terminations`, `curriculum`, `commands`, `events` and `observations`.
Implements rsl-rl-lib's VecEnv: observation groups `actor` and `critic`, `time_outs` in extras.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from genbot import spec
from genbot.cpu_threads import torch_threads
from genbot.envs import (
    commands,
    curriculum,
    events,
    observations,
    rewards,
    terminations,
)
from genbot.envs.config import EnvConfig
from genbot.envs.curriculum import xy_tracking_error
from genbot.envs.randomization import DomainRandomization
from genbot.envs.scene import Scene, build_scene
from genbot.envs.state import read_state, update_state
from genbot.generate.robot import RobotModel
from genbot.sim import make_sim

try:  # rsl-rl is the consumer; the env does not need it to run
    from rsl_rl.env import VecEnv
except ImportError:  # pragma: no cover
    VecEnv = object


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
        self.reward_weights = rewards.weights(rewards.at_full_weight(rewards.TERMS, cfg.full_weight_penalties), self.coefficients, self.device)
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
        self.episode_return, self.episode_terms = zeros(n), zeros(len(self.reward_weights.names), n)  # per active term
        self.nonfinite_resets = 0
        self.down = torch.tensor([0.0, 0.0, -1.0], device=self.device).expand(n, 3)
        self.dr = DomainRandomization(cfg.randomization, self.scene, self.sim, self.gen, self.device)
        all_ids = torch.arange(n, device=self.device)
        self.dr.resample(all_ids, self.curriculum)
        commands.resample(self, all_ids)
        self._reset(all_ids)
        self._state = read_state(self)
        self._obs = observations.observe(self)

    # ---------------------------------------------------------------- random draws (one generator, fixed order)
    def rand(self, *shape: int) -> torch.Tensor:
        """Uniform in [0, 1) from the env's generator."""
        return torch.rand(*shape, generator=self.gen, device=self.device)

    def uniform(self, *shape: int) -> torch.Tensor:
        """Uniform in [-1, 1) from the env's generator."""
        return self.rand(*shape) * 2 - 1

    # ---------------------------------------------------------------- reset
    def _reset(self, ids: torch.Tensor) -> None:
        if len(ids) == 0:
            return
        qd = events.start_state(self, ids)
        for buf in (self.actions, self.last_actions, self.last_last_actions, self.air_time):
            buf[ids] = 0.0
        self.last_qd[ids] = qd
        self.last_contact[ids] = False
        self.episode_length_buf[ids] = 0
        self.episode_steps[ids] = 0
        self.tracking_error_sum[ids] = 0.0
        self.episode_return[ids] = 0.0
        self.episode_terms[:, ids] = 0.0
        commands.resample(self, ids)
        self.sim.forward(ids.to(self.sim.device))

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
        self._state = read_state(self)
        self._obs = observations.observe(self)
        return self._obs, {}

    # ---------------------------------------------------------------- step
    def _apply_actions(self, actions: torch.Tensor) -> None:
        scene, dr = self.scene, self.dr
        self.last_last_actions[:] = self.last_actions
        self.last_actions[:] = self.actions
        self.actions[:] = spec.clip_actions(actions.to(self.device))
        delay = dr.delayed & (self.rand(self.num_envs) < 0.5)  # delayed envs lag 0 or 1 step at random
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
        with torch_threads(self.device):  # many small ops: one thread (genbot.cpu_threads)
            return self._step(actions)

    def _step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        cfg = self.cfg
        self._apply_actions(actions)
        self.sim.step(cfg.decimation)
        self.episode_length_buf += 1
        self.episode_steps += 1
        s = read_state(self)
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
        reward, terms = rewards.total(self.reward_weights, step_state, self.dt, self.curriculum)
        reward = torch.where(bad, torch.zeros_like(reward), reward)
        self.episode_return += reward
        self.tracking_error_sum += xy_tracking_error(self.commands, s["lin_vel"], cap=2.0)

        terminated = terminations.terminated(self, s, bad)
        truncated = terminations.time_out(self, terminated)
        dones = terminated | truncated
        done_ids = dones.nonzero().flatten()
        extras = {"time_outs": truncated, "log": self._log(terms, done_ids, truncated, bad, step_state.airborne_pairs)}
        self.nonfinite_resets += int(bad.sum())
        curriculum.update(self, done_ids, truncated)
        self._reset(done_ids)
        events.resample_parameters(self)
        commands.resample_some(self)
        changed = torch.cat([done_ids, events.push(self)]).unique()
        if len(changed):  # these envs' state changed after the physics step: read their rows again
            s = update_state(self, s, changed)
        self._state = s
        self._obs = observations.observe(self)
        return self._obs, reward, dones, extras

    def _log(self, terms: torch.Tensor, done_ids, truncated, bad, airborne_pairs) -> dict[str, float]:
        """The step's logged means, each group reduced in one operation over its stacked rows
        (`terms`: the active reward terms' contributions, [T, N])."""
        self.episode_terms += terms
        names = self.reward_weights.names
        log = dict(zip((f"/reward/{k}" for k in names), terms.float().mean(1).tolist()))
        # the gait, at any curriculum (T15's logged value is scaled by c)
        log.update({f"/gait/pair_airborne_{i}": v for i, v in enumerate(airborne_pairs.float().mean(0).tolist())})
        log["/env/curriculum"] = float(self.curriculum.mean())
        log["/env/nonfinite_resets"] = float(bad.sum())
        if len(done_ids):
            episode = {"/episode/return": self.episode_return[done_ids], "/episode/length": self.episode_steps[done_ids].float(),
                       "/episode/timeout_fraction": truncated[done_ids].float(),
                       "/episode/xy_tracking_error": curriculum.episode_tracking_error(self, done_ids)}
            rows = torch.cat([torch.stack(list(episode.values())), self.episode_terms[:, done_ids]])
            log.update(zip([*episode, *(f"/episode_reward/{k}" for k in names)], rows.mean(1).tolist()))
        return log

    # ---------------------------------------------------------------- views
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
