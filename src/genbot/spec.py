"""The observation and action contract: one definition that the env, the student, the demonstration
files, the ONNX export and the deployment loop all read (on numpy arrays or torch tensors).

A policy's inputs (paper Sec. 3.2, App. A):
- `joint_obs` [..., J, 3]: per joint (q - q_nominal) / 4.6, qd / 35 and the previous action / 10;
- `general_obs` [..., 20]: the 9 varying numbers (angular velocity / 50 clipped to +-1, the
  velocity command, projected gravity), then the robot's 11 constants (`generate.description`);
- `joint_descriptors` [..., J, 18]: the robot's d_j (`generate.description`).
Its output, per joint, is a raw action clipped to +-10; the joint target is
q_nominal + action_scale * action, then the software joint-limit layer (App. E.2) projects the
targets of restricted joints into their range and raises their gains to 60 / 1 while they are
outside it. The scales are the released code's (released-code note 2.3, 3.4).
"""

from __future__ import annotations

from typing import Any

JOINT_DESCRIPTOR_FIELDS: tuple[tuple[str, int], ...] = (
    ("position", 3), ("axis", 3), ("nominal", 1), ("max_torque", 1), ("max_velocity", 1),
    ("lower_limit", 1), ("upper_limit", 1), ("gains", 3), ("mass", 1), ("dimensions", 3),
)
GENERAL_CONSTANT_FIELDS: tuple[tuple[str, int], ...] = (
    ("gains", 3), ("mass", 1), ("dimensions", 3), ("joint_count", 1), ("foot_size", 3),
)
GENERAL_VARYING_FIELDS: tuple[tuple[str, int], ...] = (("angular_velocity", 3), ("command", 3), ("gravity", 3))
"""o_g = varying (per step) + constant (per robot) = 9 + 11 = 20 numbers, in this order."""

Q_SCALE = 4.6
QD_SCALE = 35.0
ACTION_SCALE = 10.0
"""The previous action's observation scale (the action's own scale per robot is `action_scale`)."""
ANG_VEL_SCALE = 50.0
LIN_VEL_SCALE = 10.0
AIR_SCALE = 2.5
"""Critic-only scales (linear velocity, feet air time)."""
ACTION_CLIP = 10.0
HIGH_GAIN_KP = 60.0
HIGH_GAIN_KD = 1.0

JOINT_OBS_FIELDS: tuple[tuple[str, str], ...] = (
    ("position", f"(q - q_nominal) / {Q_SCALE:g}"), ("velocity", f"qd / {QD_SCALE:g}"),
    ("previous_action", f"previous_action / {ACTION_SCALE:g}"),
)
DESCRIPTOR_DIM = sum(w for _, w in JOINT_DESCRIPTOR_FIELDS)
JOINT_OBS_DIM = len(JOINT_OBS_FIELDS)
GENERAL_VARYING_DIM = sum(w for _, w in GENERAL_VARYING_FIELDS)
GENERAL_CONSTANT_DIM = sum(w for _, w in GENERAL_CONSTANT_FIELDS)
GENERAL_DIM = GENERAL_VARYING_DIM + GENERAL_CONSTANT_DIM


def _xp(x: Any):
    """numpy for arrays, torch for tensors (torch is imported only when a tensor is given)."""
    import numpy as np

    if isinstance(x, np.ndarray) or not hasattr(x, "detach"):
        return np
    import torch

    return torch


def joint_position(q, nominal):
    return (q - nominal) / Q_SCALE


def joint_velocity(qd):
    return qd / QD_SCALE


def previous_action(actions):
    return actions / ACTION_SCALE


def angular_velocity(w):
    return _xp(w).clip(w / ANG_VEL_SCALE, -1, 1)


def joint_obs(position, velocity, previous):
    """Stack the three per-joint fields (each already scaled) into [..., J, 3]."""
    return _xp(position).stack([position, velocity, previous], -1)


def general_varying(angular, command, gravity):
    """[..., 9]: scaled angular velocity, command, projected gravity."""
    xp = _xp(angular)
    return xp.concatenate([angular, command, gravity], -1) if xp.__name__ == "numpy" else xp.cat([angular, command, gravity], -1)


def general_obs(varying, constants):
    """[..., 20]: the varying part, then the robot's constants broadcast over the batch."""
    xp = _xp(varying)
    if xp.__name__ == "numpy":
        return xp.concatenate([varying, xp.broadcast_to(constants, (*varying.shape[:-1], constants.shape[-1]))], -1)
    return xp.cat([varying, constants.expand(*varying.shape[:-1], -1)], -1)


def clip_actions(actions):
    return _xp(actions).clip(actions, -ACTION_CLIP, ACTION_CLIP)


def joint_targets(nominal, action_scale, actions):
    """PD targets of (clipped) actions: q_nominal + action_scale * action."""
    return nominal + action_scale * actions


def apply_joint_limits(q, target, lower, upper, restricted, kp, kd):
    """The software joint-limit layer: (target, kp, kd) after it; `kp`/`kd` are the nominal gains.
    For restricted joints the commanded target is projected into the range, and while the measured
    angle is outside it the joint's gains switch to HIGH_GAIN_KP / HIGH_GAIN_KD until it re-enters."""
    xp = _xp(q)
    clamped = xp.minimum(xp.maximum(target, lower), upper)
    target = xp.where(restricted, clamped, target)
    outside = restricted & ((q < lower) | (q > upper))
    return target, xp.where(outside, HIGH_GAIN_KP, kp), xp.where(outside, HIGH_GAIN_KD, kd)


def layout() -> dict[str, Any]:
    """The contract as data (stored in ONNX metadata and demonstration files)."""
    return {
        "joint_descriptors": [f"{n}[{w}]" for n, w in JOINT_DESCRIPTOR_FIELDS],
        "joint_obs": [expr for _, expr in JOINT_OBS_FIELDS],
        "general_obs": [f"{n}[{w}]" for n, w in GENERAL_VARYING_FIELDS + GENERAL_CONSTANT_FIELDS],
        "normalisation": {"angular_velocity": f"clip(w / {ANG_VEL_SCALE:g}, -1, 1)", "command": "raw, trunk frame",
                          "gravity": "projected unit vector"},
        "actions": f"raw, clipped to +-{ACTION_CLIP:g}; joint target = q_nominal + action_scale * action",
        "joint_limit_layer": {"restricted_targets": "projected into the soft range",
                              "gains_outside_range": [HIGH_GAIN_KP, HIGH_GAIN_KD]},
    }
