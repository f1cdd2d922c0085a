"""The paper's 18 reward terms (Table 2) as small named functions, and their coefficients as data.

Each term returns its per-env value with its sign (tracking terms >= 0, penalties <= 0).
The environment multiplies by the coefficient, scales penalties by the env's curriculum
coefficient, sums, multiplies by the control dt (0.02) and clips at 0, so a 1000-step return is
at most 60 (quadruped, hexapod) or 90 (humanoid). Joint terms average over joints and feet terms
over feet (or foot pairs), as the paper says, so robots with more joints are not penalised more.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import torch

from genbot.errors import GenbotError

TRACKING_SIGMA_SQ = 0.25
AIR_TIME_TARGET = 0.5  # s
LIMIT_FRACTION = 0.9  # soft position/velocity limits at 90 % of the range


@dataclass
class StepState:
    """What the reward terms read, computed once per control step (all [N, ...] tensors)."""

    command: torch.Tensor  # [N, 3] vx, vy, yaw rate (trunk frame)
    lin_vel: torch.Tensor  # [N, 3] trunk frame
    ang_vel: torch.Tensor  # [N, 3] trunk frame
    roll_pitch: torch.Tensor  # [N, 2]
    q: torch.Tensor  # [N, J]
    qd: torch.Tensor
    qdd: torch.Tensor
    torque: torch.Tensor
    action: torch.Tensor
    last_action: torch.Tensor
    last_last_action: torch.Tensor
    height: torch.Tensor  # [N]
    first_contact: torch.Tensor  # [N, F] bool, touchdown this step
    last_air_time: torch.Tensor  # [N, F] s, duration of the swing that just ended
    contact: torch.Tensor  # [N, F] bool
    airborne_pairs: torch.Tensor  # [N, P] bool, both feet of a left/right pair in the air (pairs_airborne)
    feet_y: torch.Tensor  # [N, F] lateral foot positions in the trunk frame
    foot_force: torch.Tensor  # [N, F] net contact force norm (N)
    self_contact: torch.Tensor  # [N] bool
    nominal: torch.Tensor  # [J]
    soft_lower: torch.Tensor  # [J]
    soft_upper: torch.Tensor
    max_velocity: torch.Tensor
    nominal_height: float
    feet_y_target: float
    foot_pairs: list[tuple[int, int]]


def _standing(s: StepState) -> torch.Tensor:
    return (s.command == 0).all(dim=1)


def xy_tracking(s):
    return torch.exp(-((s.command[:, :2] - s.lin_vel[:, :2]) ** 2).sum(1) / TRACKING_SIGMA_SQ)


def yaw_tracking(s):
    return torch.exp(-((s.command[:, 2] - s.ang_vel[:, 2]) ** 2) / TRACKING_SIGMA_SQ)


def z_velocity(s):
    return -s.lin_vel[:, 2] ** 2


def roll_pitch_velocity(s):
    return -(s.ang_vel[:, :2] ** 2).sum(1)


def roll_pitch_angle(s):
    return -(s.roll_pitch**2).sum(1)


def joint_nominal(s):
    return -((s.q - s.nominal) ** 2).mean(1)


def joint_position_limits(s):
    centre, half = (s.soft_upper + s.soft_lower) / 2, (s.soft_upper - s.soft_lower) / 2
    return -((s.q - centre).abs() > LIMIT_FRACTION * half).float().mean(1)


def joint_velocity_limits(s):
    return -(s.qd.abs() > LIMIT_FRACTION * s.max_velocity).float().mean(1)


def joint_acceleration(s):
    return -(s.qdd**2).mean(1)


def joint_torque(s):
    return -(s.torque**2).mean(1)


def action_rate(s):
    return -((s.action - s.last_action) ** 2).mean(1)


def action_smoothness(s):
    return -((s.action - 2 * s.last_action + s.last_last_action) ** 2).mean(1)


def walking_height(s):
    return -((s.height - s.nominal_height) ** 2)


def air_time(s):
    """Rewards swings longer than 0.5 s at touchdown (legged_gym's sign; the table prints a minus)."""
    value = (s.first_contact.float() * (s.last_air_time - AIR_TIME_TARGET)).mean(1)
    return torch.where(_standing(s), torch.zeros_like(value), value)


def _pair_mean(s: StepState, fn: Callable[[int, int], torch.Tensor]) -> torch.Tensor:
    if not s.foot_pairs:
        return torch.zeros(s.q.shape[0], device=s.q.device)
    return torch.stack([fn(a, b) for a, b in s.foot_pairs], 1).float().mean(1)


def pairs_airborne(contact: torch.Tensor, foot_pairs: list[tuple[int, int]]) -> torch.Tensor:
    """[N, P] bool: both feet of each left/right pair off the ground. T15 penalises it, and its share
    of steps is the gait's signature (a trot keeps one foot of each pair down; a bound lifts a pair)."""
    left, right = [a for a, _ in foot_pairs], [b for _, b in foot_pairs]
    return ~contact[:, left] & ~contact[:, right]


def symmetry(s):
    """Both feet of a left/right pair in the air at once (0 for a robot without pairs)."""
    return -s.airborne_pairs.float().sum(1) / max(len(s.foot_pairs), 1)


def feet_y_distance(s):
    distance = _pair_mean(s, lambda a, b: (s.feet_y[:, a] - s.feet_y[:, b]).abs())
    return -((distance - s.feet_y_target) ** 2)


def feet_force(s):
    """Mean net contact force per foot, in N (the paper's |f|^2 in newtons^2 would swamp the reward)."""
    return -s.foot_force.mean(1)


def self_collision(s):
    return -s.self_contact.float()


def stand_still(s):
    """Released-code extra term: stay at the nominal pose when commanded to stand."""
    return -_standing(s).float() * ((s.q - s.nominal) ** 2).mean(1)


@dataclass(frozen=True)
class RewardTerm:
    """A reward term: its function and whether the curriculum coefficient c scales it."""

    fn: Callable[[StepState], torch.Tensor]
    curriculum_scaled: bool = True
    """Every penalty is scaled by c (the paper, App. A); the tracking terms are not."""


TERMS: dict[str, RewardTerm] = {
    "T1_xy_tracking": RewardTerm(xy_tracking, curriculum_scaled=False),
    "T2_yaw_tracking": RewardTerm(yaw_tracking, curriculum_scaled=False),
    "T3_z_velocity": RewardTerm(z_velocity),
    "T4_roll_pitch_velocity": RewardTerm(roll_pitch_velocity),
    "T5_roll_pitch_angle": RewardTerm(roll_pitch_angle),
    "T6_joint_nominal": RewardTerm(joint_nominal),
    "T7_joint_position_limits": RewardTerm(joint_position_limits),
    "T8_joint_velocity_limits": RewardTerm(joint_velocity_limits),
    "T9_joint_acceleration": RewardTerm(joint_acceleration),
    "T10_joint_torque": RewardTerm(joint_torque),
    "T11_action_rate": RewardTerm(action_rate),
    "T12_action_smoothness": RewardTerm(action_smoothness),
    "T13_walking_height": RewardTerm(walking_height),
    "T14_air_time": RewardTerm(air_time),
    "T15_symmetry": RewardTerm(symmetry),
    "T16_feet_y_distance": RewardTerm(feet_y_distance),
    "T17_feet_force": RewardTerm(feet_force),
    "T18_self_collision": RewardTerm(self_collision),
    "stand_still": RewardTerm(stand_still),
}


def at_full_weight(terms: dict[str, RewardTerm], penalties: tuple[str, ...]) -> dict[str, RewardTerm]:
    """`terms` with the named penalties no longer scaled by c (EnvConfig.full_weight_penalties)."""
    scaled = [t for t, term in terms.items() if term.curriculum_scaled]
    for name in penalties:
        if name not in scaled:
            raise GenbotError(f"full-weight penalty {name!r}: expected one of {', '.join(scaled)}")
    return {name: replace(term, curriculum_scaled=False) if name in penalties else term for name, term in terms.items()}


@dataclass(frozen=True)
class Weights:
    """The active terms (coefficient != 0) in TERMS order, with their coefficients and curriculum
    scaling as [T, 1] columns: built once per env, so a step weighs all terms in three ops."""

    names: tuple[str, ...]
    fns: tuple[Callable[[StepState], torch.Tensor], ...]
    coefficient: torch.Tensor  # [T, 1] float32
    scaled: torch.Tensor  # [T, 1] bool


def weights(terms: dict[str, RewardTerm], coefficients: dict[str, float], device: torch.device | str) -> Weights:
    active = [(name, term) for name, term in terms.items() if coefficients[name] != 0.0]
    return Weights(
        names=tuple(name for name, _ in active), fns=tuple(term.fn for _, term in active),
        coefficient=torch.tensor([[coefficients[name]] for name, _ in active], dtype=torch.float32, device=device),
        scaled=torch.tensor([[term.curriculum_scaled] for _, term in active], dtype=torch.bool, device=device),
    )


def total(w: Weights, s: StepState, dt: float, curriculum: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The step reward clipped at 0 (App. A) and each active term's contribution [T, N]: coef x term
    x dt, times c for the curriculum-scaled terms. The sum runs term by term, in TERMS order (a
    reduction over the stacked terms rounds differently)."""
    values = torch.stack([fn(s) for fn in w.fns]) * w.coefficient * dt
    values = values * torch.where(w.scaled, curriculum, 1.0)
    out = torch.zeros_like(curriculum)
    for row in values:
        out += row
    return out.clamp(min=0.0), values


_PAPER = {
    "T1_xy_tracking": 2.0, "T2_yaw_tracking": 1.0, "T3_z_velocity": 2.0, "T4_roll_pitch_velocity": 0.05,
    "T5_roll_pitch_angle": 5.0, "T6_joint_nominal": 14.4, "T7_joint_position_limits": 120.0,
    "T8_joint_velocity_limits": 10.0, "T9_joint_acceleration": 5e-6, "T10_joint_torque": 2.4e-4,
    "T11_action_rate": 0.12, "T12_action_smoothness": 0.12, "T13_walking_height": 30.0, "T14_air_time": 0.1,
    "T15_symmetry": 0.5, "T16_feet_y_distance": 2.0, "T17_feet_force": 8e-3, "T18_self_collision": 1.0,
    "stand_still": 0.0,
}
_HUMANOID = {"T1_xy_tracking": 3.0, "T2_yaw_tracking": 1.5, "T6_joint_nominal": 43.2, "T17_feet_force": 6e-3}
# The released configs (released-code note 3.6): stand-still on, T17/T18 off, and per-class changes.
_RELEASED = {"stand_still": 5.0, "T17_feet_force": 0.0, "T18_self_collision": 0.0}
_RELEASED_LEGGED = {"T6_joint_nominal": 0.0, "T10_joint_torque": 2.4e-3}

PRESETS: dict[str, dict[str, dict[str, float]]] = {
    "paper": {
        "quadruped": dict(_PAPER),
        "hexapod": dict(_PAPER),
        "humanoid": {**_PAPER, **_HUMANOID},
    },
    "released": {
        "quadruped": {**_PAPER, **_RELEASED, **_RELEASED_LEGGED, "T14_air_time": 0.2, "T15_symmetry": 1.0},
        "hexapod": {**_PAPER, **_RELEASED, **_RELEASED_LEGGED},
        "humanoid": {**_PAPER, **_HUMANOID, **_RELEASED},
    },
}


def coefficients(preset: str, robot_class: str, overrides: dict[str, float] | None = None) -> dict[str, float]:
    if preset not in PRESETS:
        raise GenbotError(f"reward preset {preset!r}: expected one of {', '.join(PRESETS)}")
    coefs = dict(PRESETS[preset][robot_class])
    for name, value in (overrides or {}).items():
        if name not in TERMS:
            raise GenbotError(f"reward override {name!r}: expected one of {', '.join(TERMS)}")
        coefs[name] = value
    return coefs
