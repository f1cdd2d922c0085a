"""The robot's state as the rewards, terminations and observations read it, from the simulator's
buffers once per control step, and the quaternion maths that frames it in the trunk."""

from __future__ import annotations

import torch

from genbot.envs.view import EnvView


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


def read_state(env: EnvView, ids: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Joint and trunk state in the trunk frame, contacts (a body touches when its contact sensor
    reads > 1 N, as released) and the feet's lateral positions; of every env, or of the envs `ids`
    only (every quantity is per env, so their rows are the same numbers either way).

    Each step runs this on every env, so it keeps its op count low: the contact forces' norms once
    for all bodies (a vector's norm does not depend on the layout it is read from, so the feet's are
    the same numbers), one rotation into the trunk frame for gravity, the trunk's velocity and the
    feet, and joint columns as slices where the joints' addresses are consecutive."""
    sim, scene = env.sim, env.scene
    rows = None if ids is None else ids.to(sim.device)
    # a copy, never a view of the simulator's live buffers (Warp's are float32 already): the
    # state is what this step read, and the last step's joint velocities are kept for the next
    get = lambda t: (t if rows is None else t[rows]).to(env.device, torch.float32, copy=True)  # noqa: E731
    qpos, qvel = get(sim.qpos), get(sim.qvel)
    quat = qpos[:, 3:7]
    sensors = get(sim.sensordata)
    nb = len(scene.contact_bodies)
    blocks = sensors[:, scene.contact_sensor_adr : scene.contact_sensor_adr + 4 * nb].reshape(-1, nb, 4)
    force = blocks[..., 1:].norm(dim=-1)  # [N, B]
    touching = (blocks[..., 0] > 0) & (force > 1.0)
    nonfoot = touching.clone()
    nonfoot[:, scene.foot_slots] = False
    xpos = get(sim.xpos)
    world = torch.cat([env.down[: len(quat), None], qvel[:, None, 0:3], xpos[:, scene.feet] - xpos[:, scene.trunk : scene.trunk + 1]], 1)
    local = quat_rotate_inverse(quat, world)  # [N, 2 + F, 3]
    gravity = local[:, 0]
    return {
        "qpos": qpos,
        "q": qpos[:, scene.q_cols],
        "qd": qvel[:, scene.qd_cols],
        "height": qpos[:, 2],
        "lin_vel": local[:, 1],
        "ang_vel": qvel[:, 3:6],  # the free joint's angular velocity is already in the body frame
        "gravity": gravity,
        "roll_pitch": torch.stack([torch.atan2(gravity[:, 1], -gravity[:, 2]), torch.asin((-gravity[:, 0]).clamp(-1, 1))], 1),
        "torque": get(sim.actuator_force),
        "foot_force": force[:, scene.foot_slots],
        "contact": touching[:, scene.foot_slots],
        "nonfoot_contact": nonfoot.any(1),
        "self_contact": sensors[:, scene.self_sensor_adr] > 0,
        "feet_y": local[:, 2:, 1],
    }


def update_state(env: EnvView, state: dict[str, torch.Tensor], ids: torch.Tensor) -> dict[str, torch.Tensor]:
    """`state` with the rows `ids` read again (after resets and pushes changed those envs), as new
    tensors: the old ones may be held elsewhere (the last step's contacts and joint velocities)."""
    fresh = read_state(env, ids)
    return {k: v.index_put((ids,), fresh[k]) for k, v in state.items()}
