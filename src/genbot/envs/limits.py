"""The software joint-limit layer (App. E.2), shared by the simulated MDP and real deployment.

For restricted joints: (1) the commanded target is projected into the restricted range;
(2) while the measured angle is outside it, that joint's gains switch to Kp 60 / Kd 1 until it
re-enters. Works on torch tensors or numpy arrays of shape [..., J].
"""

from __future__ import annotations


def apply_joint_limits(q, target, lower, upper, restricted, kp, kd, high_kp: float = 60.0, high_kd: float = 1.0):
    """Returns (target, kp, kd) after the layer; `kp`/`kd` are the nominal per-joint gains."""
    xp = _namespace(q)
    clamped = xp.minimum(xp.maximum(target, lower), upper)
    target = xp.where(restricted, clamped, target)
    outside = restricted & ((q < lower) | (q > upper))
    return target, xp.where(outside, high_kp, kp), xp.where(outside, high_kd, kd)


def _namespace(x):
    import numpy as np

    if isinstance(x, np.ndarray):
        return np
    import torch

    return torch
