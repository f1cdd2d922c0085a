"""Exact axis-aligned boxes of MuJoCo collision geoms at a given pose.

Spawn height, the robot bounding box D and the foot size all come from here, for generated and
imported robots alike. Boxes are exact for primitives (the released code approximated cylinders
by capsule boxes and spheres by cube corners, released-code note 7.2.4); meshes use MuJoCo's own geom AABB.
"""

from __future__ import annotations

import mujoco
import numpy as np


def collision_geoms(model: mujoco.MjModel, bodies: np.ndarray | None = None) -> np.ndarray:
    """Robot geoms that take part in contacts (world-body geoms such as the floor excluded)."""
    ids = np.arange(model.ngeom)
    keep = (model.geom_bodyid > 0) & ((model.geom_contype != 0) | (model.geom_conaffinity != 0))
    if bodies is not None:
        keep &= np.isin(model.geom_bodyid, bodies)
    return ids[keep]


def geom_extents(model: mujoco.MjModel, geom: int, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre offset, half extents) of one geom whose frame has rotation `rot` in the target frame."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    absr = np.abs(rot)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return np.zeros(3), np.full(3, size[0])
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return np.zeros(3), size[1] * absr[:, 2] + size[0]
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        axis = rot[:, 2]
        return np.zeros(3), size[1] * np.abs(axis) + size[0] * np.sqrt(np.clip(1.0 - axis**2, 0.0, 1.0))
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return np.zeros(3), absr @ size[:3]
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return np.zeros(3), np.sqrt((rot * size[:3]) ** 2 @ np.ones(3))
    centre, half = model.geom_aabb[geom, :3], model.geom_aabb[geom, 3:]
    return rot @ centre, absr @ half


def aabb(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray, frame_body: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Box over `geoms` in the frame of `frame_body` (0 = world), from the kinematics in `data`."""
    if len(geoms) == 0:
        raise ValueError("no collision geoms to bound")
    frame_rot = data.xmat[frame_body].reshape(3, 3)
    frame_pos = data.xpos[frame_body]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in geoms:
        rot = frame_rot.T @ data.geom_xmat[g].reshape(3, 3)
        centre = frame_rot.T @ (data.geom_xpos[g] - frame_pos)
        offset, half = geom_extents(model, int(g), rot)
        lo = np.minimum(lo, centre + offset - half)
        hi = np.maximum(hi, centre + offset + half)
    return lo, hi
