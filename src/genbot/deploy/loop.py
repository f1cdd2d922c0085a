"""A 50 Hz control loop around the ONNX policy, for real robots and their simulated stand-in.

A robot speaks a two-call protocol: `read_state()` (joint angles and velocities, IMU angular
velocity and gravity, a timestamp) and `send(targets, kp, kd)` (joint targets and PD gains for
its own controller). Each tick the loop builds URMA's observations from the state, runs the
policy, turns actions into targets (q_nom + sigma * a), applies the command caps and the
software joint-limit layer, and sends. A watchdog holds the nominal pose with the nominal gains
whenever the state is stale or anything is non-finite. Timing jitter is measured every tick.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import mujoco
import numpy as np

from genbot import spec
from genbot.envs.config import EnvConfig
from genbot.generate.robot import RobotModel


@dataclass
class RobotState:
    q: np.ndarray
    qd: np.ndarray
    angular_velocity: np.ndarray  # trunk frame
    gravity: np.ndarray  # unit vector in the trunk frame
    stamp: float  # time.monotonic() of the measurement


class RobotInterface(Protocol):
    def read_state(self) -> RobotState: ...

    def send(self, targets: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None: ...


class SimulatedRobot:
    """The protocol over MuJoCo: `send` applies PD targets and advances one control period."""

    def __init__(self, robot: RobotModel) -> None:
        from genbot.envs.scene import build_scene

        self.scene = build_scene(robot)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        mujoco.mj_forward(self.model, self.data)
        self.substeps = max(1, int(round(EnvConfig().control_dt / self.model.opt.timestep)))  # the policy's training rate
        self.qadr, self.vadr = self.scene.qpos_adr.numpy(), self.scene.dof_adr.numpy()

    def read_state(self) -> RobotState:
        d = self.data
        rot = d.xmat[self.scene.trunk].reshape(3, 3)
        return RobotState(d.qpos[self.qadr].copy(), d.qvel[self.vadr].copy(), d.qvel[3:6].copy(),
                          rot.T @ np.array([0.0, 0.0, -1.0]), time.monotonic())

    def send(self, targets: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        self.model.actuator_gainprm[:, 0] = kp
        self.model.actuator_biasprm[:, 1] = -kp
        self.model.actuator_biasprm[:, 2] = -kd
        self.data.ctrl[:] = targets
        mujoco.mj_step(self.model, self.data, self.substeps)

    @property
    def trunk_height(self) -> float:
        return float(self.data.qpos[2])


@dataclass
class LoopReport:
    steps: int = 0
    watchdog_holds: int = 0
    periods_ms: list[float] = field(default_factory=list)
    compute_ms: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        p = np.asarray(self.periods_ms) if self.periods_ms else np.zeros(1)
        c = np.asarray(self.compute_ms) if self.compute_ms else np.zeros(1)
        return {"steps": self.steps, "watchdog_holds": self.watchdog_holds, "period_mean_ms": float(p.mean()),
                "period_jitter_std_ms": float(p.std()), "period_max_ms": float(p.max()),
                "compute_mean_ms": float(c.mean()), "compute_p99_ms": float(np.percentile(c, 99))}


class ControlLoop:
    def __init__(self, robot: RobotInterface, policy: Callable, description: RobotModel, max_speed: float | None = None,
                 stale_after: float = 0.05) -> None:
        desc = description.description
        self.robot, self.policy = robot, policy
        self.dt = EnvConfig().control_dt  # the policy acts at the rate it was trained at
        self.max_speed, self.stale_after = max_speed, stale_after
        self.nominal = np.asarray(desc.nominal, dtype=np.float32)
        self.sigma = desc.action_scale
        self.lower, self.upper = np.asarray(desc.soft_lower), np.asarray(desc.soft_upper)
        self.restricted = np.array([n in desc.restricted_joints for n in desc.joint_names])
        j = desc.num_joints
        self.kp, self.kd = np.full(j, desc.kp), np.full(j, desc.kd)
        self.d = description.joint_descriptors[None].astype(np.float32)
        self.constants = description.general_constants.astype(np.float32)
        self.previous = np.zeros(j, dtype=np.float32)
        self.report = LoopReport()

    def hold(self) -> None:
        self.report.watchdog_holds += 1
        self.previous[:] = 0.0
        self.robot.send(self.nominal.astype(np.float64), self.kp, self.kd)

    def observe(self, state: RobotState, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The policy's `joint_obs` [J, 3] and `general_obs` [20] of a measured state (`genbot.spec`)."""
        joint_obs = spec.joint_obs(spec.joint_position(state.q, self.nominal), spec.joint_velocity(state.qd),
                                   spec.previous_action(self.previous))
        varying = spec.general_varying(spec.angular_velocity(state.angular_velocity), command, state.gravity)
        return joint_obs.astype(np.float32), spec.general_obs(varying, self.constants).astype(np.float32)

    def tick(self, command: np.ndarray) -> None:
        state = self.robot.read_state()
        self.report.steps += 1
        values = (state.q, state.qd, state.angular_velocity, state.gravity)
        if time.monotonic() - state.stamp > self.stale_after or not all(np.isfinite(v).all() for v in values):
            return self.hold()
        command = np.asarray(command, dtype=np.float32)
        if self.max_speed is not None:
            command = np.clip(command, -self.max_speed, self.max_speed)
        joint_obs, general = self.observe(state, command)
        actions = np.asarray(self.policy(self.d, joint_obs[None], general[None]))[0]
        if not np.isfinite(actions).all():
            return self.hold()
        actions = spec.clip_actions(actions)
        targets, kp, kd = spec.apply_joint_limits(state.q, spec.joint_targets(self.nominal, self.sigma, actions), self.lower,
                                                  self.upper, self.restricted, self.kp, self.kd)
        self.previous = actions.astype(np.float32)
        self.robot.send(targets.astype(np.float64), kp, kd)

    def run(self, seconds: float, command: Callable[[float], np.ndarray], realtime: bool = True) -> LoopReport:
        """Tick at the loop rate for `seconds`; `command(t)` gives the velocity command."""
        steps = int(math.ceil(seconds / self.dt))
        start = last = time.perf_counter()
        for k in range(steps):
            if realtime:
                deadline = start + k * self.dt
                while (now := time.perf_counter()) < deadline:
                    time.sleep(min(0.001, deadline - now))
            t0 = time.perf_counter()
            if k:
                self.report.periods_ms.append((t0 - last) * 1e3)
            last = t0
            self.tick(command(k * self.dt))
            self.report.compute_ms.append((time.perf_counter() - t0) * 1e3)
        return self.report
