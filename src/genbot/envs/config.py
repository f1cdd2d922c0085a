"""Typed configuration of the locomotion MDP (paper App. A); defaults are the paper's values."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class RandomizationConfig:
    """Paper Table 1, values at curriculum coefficient 1. Ranges are (low, high)."""

    resample_probability: float = 0.002  # per env and control step
    action_delay_chance: float = 0.05
    motor_strength: tuple[float, float] = (0.5, 1.5)
    p_gain_factor: tuple[float, float] = (0.5, 1.5)
    d_gain_factor: tuple[float, float] = (0.5, 1.5)
    joint_offset: tuple[float, float] = (-0.05, 0.05)
    start_orientation: tuple[float, float] = (-0.0625, 0.0625)  # x pi, roll and pitch; yaw is free
    start_joint_position: tuple[float, float] = (-0.5, 0.5)  # factor on q_nom: q_nom * (1 + u)
    start_joint_velocity: tuple[float, float] = (-0.5, 0.5)  # x max velocity, clipped to +-1 rad/s
    start_linear_velocity: tuple[float, float] = (-0.5, 0.5)
    start_angular_velocity: tuple[float, float] = (-0.5, 0.5)
    joint_position_noise: float = 0.01
    joint_velocity_noise: float = 1.5
    angular_velocity_noise: float = 0.2
    gravity_noise: float = 0.05
    joint_dropout_chance: float = 0.05
    static_friction: tuple[float, float] = (0.05, 2.0)
    restitution: tuple[float, float] = (0.0, 1.0)
    added_mass: tuple[float, float] = (-2.0, 2.0)
    gravity_z: tuple[float, float] = (-10.81, -8.81)
    joint_friction: tuple[float, float] = (0.0, 0.01)
    joint_armature: tuple[float, float] = (0.0, 0.01)
    push_velocity: tuple[float, float] = (-1.0, 1.0)  # each of x, y, z, added to the trunk velocity
    push_probability: float = 0.002


@dataclass(frozen=True)
class EnvConfig:
    num_envs: int = 256
    backend: str = "cpu"
    device: str = "cpu"
    seed: int = 0
    episode_length: int = 1000  # control steps (20 s)
    physics_dt: float = 0.005
    decimation: int = 4  # -> 50 Hz control
    command_resample_probability: float = 0.002
    command_zero_below: float = 0.02
    command_zero_chance: float = 0.05
    reward_preset: str = "paper"
    reward_overrides: dict[str, float] = field(default_factory=dict)
    curriculum_step: float = 0.01
    curriculum_tracking_threshold: float = 0.4  # m/s
    full_weight_penalties: tuple[str, ...] = ()
    """Penalty terms held at their full coefficient at every curriculum coefficient. The paper
    scales every penalty by c; the `cpu` expert preset holds T15 (experts/config.py says why)."""
    critic_randomization: bool = False
    """Append the env's domain-randomisation draws (actuator gain factors, joint offsets, friction,
    restitution, added mass, gravity, action delay) to the critic's observation, an asymmetric
    critic beyond the paper's (whose privileged part is state only). The actor never sees them.
    No preset sets it: in a 60-minute benchmark screen it learned slower (docs/experiments/2026-12-17-benchmark-diary.md)."""
    fixed_curriculum: float | None = None
    """Evaluation/collection: every env at this coefficient (1.0 = the paper's protocol), no updates."""
    humanoid_height_termination: float = 0.8  # x nominal trunk height
    floor_pairs: bool = True
    """The floor's contacts as explicit geom pairs (scene.py: same physics, less time); False keeps
    them in MuJoCo's broadphase, the baseline of benchmarks/env_step.py."""
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)

    @property
    def control_dt(self) -> float:
        return self.physics_dt * self.decimation
