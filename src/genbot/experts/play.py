"""Render a policy rollout to MP4 or GIF with MuJoCo's offscreen renderer (headless: MUJOCO_GL=egl or osmesa)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from genbot.envs import EnvConfig, LocomotionEnv
from genbot.experts.policy import Policy
from genbot.experts.run_config import policy_env_config
from genbot.generate.robot import RobotModel
from genbot.io import atomic_write_bytes


def play(policy: Policy, robot: RobotModel, out: Path, steps: int = 500, curriculum: float = 0.0,
         width: int = 640, height: int = 480, seed: int = 0, env_config: EnvConfig | None = None, every: int = 2) -> Path:
    """`env_config` (default: the policy's own run config, else the paper's MDP) at `curriculum`.
    An `.mp4` gets every control step (50 fps); a `.gif` every `every`-th (25 fps), for reports."""
    import imageio.v2 as imageio

    base = policy_env_config(policy, env_config)
    env = LocomotionEnv(robot, replace(base, num_envs=1, seed=seed, fixed_curriculum=curriculum, backend="cpu", device="cpu"))
    model = env.scene.model
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.distance = max(1.5, 4.0 * env.scene.nominal_height)
    camera.elevation, camera.azimuth = -15.0, 135.0
    out = Path(out)
    gif = out.suffix.lower() == ".gif"
    tmp = out.with_name(f".{out.name}.tmp{out.suffix if gif else '.mp4'}")
    fps = int(round(1 / env.dt)) // (every if gif else 1)
    options = {"duration": 1000 / fps, "loop": 0} if gif else {"fps": fps, "macro_block_size": 1}
    with mujoco.Renderer(model, height, width) as renderer, imageio.get_writer(tmp, **options) as writer:
        for step in range(steps):
            env.step(policy.act(env))
            if gif and step % every:
                continue
            env.sim.batch.get_data(0, data)
            mujoco.mj_forward(model, data)
            camera.lookat[:] = data.qpos[:3] * np.array([1.0, 1.0, 0.6])
            renderer.update_scene(data, camera)
            writer.append_data(renderer.render())
    atomic_write_bytes(out, tmp.read_bytes())
    tmp.unlink()
    return out
