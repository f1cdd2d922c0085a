"""A browser viewer for any robot and policy: `genbot view ROBOT [--policy P]`.

Built on mjviser (a MuJoCo scene over viser, served on localhost, no display needed): mjviser
keeps its own simulation controls (pause, step, speed, reset, camera, contact forces) and calls
back here once per control step. Each callback runs one step of a one-env copy of the locomotion
MDP (at curriculum 0 unless asked: no randomisation, no pushes) and mirrors its state into the
viewer. Without a policy the robot holds its nominal pose (action 0). With one, it follows the
velocity command set with three sliders, and a panel shows the live joint angles, torques and
reward terms. mjviser is chosen over raw viser because it already turns an MjModel into a viser
scene (meshes, primitives, textures) and runs the timing loop; it needs only mujoco >= 3.6.
"""

from __future__ import annotations

import copy
import os
import signal
import threading
from dataclasses import replace
from typing import Any

import mujoco
import torch

from genbot.envs import EnvConfig, LocomotionEnv
from genbot.errors import GenbotError
from genbot.experts.run_config import policy_env_config
from genbot.generate.robot import RobotModel

COMMAND_RANGE = 1.0  # m/s and rad/s: the MDP's command range (App. A)
PANEL_EVERY = 10  # control steps between panel refreshes (5 Hz at 50 Hz control)


def _check_host(host: str) -> None:
    """One error line for an address this machine cannot serve on: viser retries a failed bind on
    the next port, up to 1,000 times, and never raises, so a bad `--host` would hang."""
    import socket

    try:
        family, kind, _, _, address = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)[0]
        with socket.socket(family, kind) as probe:
            probe.bind(address)
    except OSError as e:
        raise GenbotError(f"--host {host}: cannot serve on it ({e.strerror or e})") from None


class PolicyViewer:
    """Serve the robot (and policy) at http://host:port; `run(seconds)` blocks until Ctrl-C or the
    time is up."""

    def __init__(self, robot: RobotModel, name: str, policy=None, host: str = "127.0.0.1", port: int = 8080,
                 curriculum: float = 0.0, env_config: EnvConfig | None = None) -> None:
        import viser

        _check_host(host)
        base = policy_env_config(policy, env_config)
        self.env = LocomotionEnv(robot, replace(base, num_envs=1, seed=0, fixed_curriculum=curriculum, backend="cpu", device="cpu",
                                                command_resample_probability=0.0))
        self.policy, self.name, self.joint_names = policy, name, list(robot.description.joint_names)
        # The viewer's copy of the model only renders; its step is the control period, so mjviser
        # calls back once per control step (the env runs its own physics substeps).
        self.model = copy.deepcopy(self.env.scene.model)
        self.model.opt.timestep = self.env.dt
        self.data = mujoco.MjData(self.model)
        self.host = host
        self.server = viser.ViserServer(host=host, port=port, verbose=False)  # a taken port: viser serves on the next free one
        self.port = self.server.get_port()
        self.steps = 0
        self.last: dict[str, Any] = {}
        self._gui()
        self._mirror()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def _gui(self) -> None:
        gui = self.server.gui
        with gui.add_folder("GenBot"):
            gui.add_markdown(f"**{self.name}**, {self.env.num_actions} joints; policy: "
                             f"{getattr(self.policy, 'name', None) or 'none (nominal pose)'}")
            self.sliders = [gui.add_slider(label, min=-COMMAND_RANGE, max=COMMAND_RANGE, step=0.05, initial_value=value)
                            for label, value in (("command vx (m/s)", 0.5 if self.policy else 0.0), ("command vy (m/s)", 0.0),
                                                 ("command yaw (rad/s)", 0.0))]
            self.panel = gui.add_markdown("")

    def _mirror(self) -> None:
        """Copy env 0's state into the viewer's data."""
        self.data.qpos[:] = self.env.sim.qpos[0].double().numpy()
        self.data.qvel[:] = self.env.sim.qvel[0].double().numpy()
        mujoco.mj_forward(self.model, self.data)

    def step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        env = self.env
        env.commands[0] = torch.tensor([s.value for s in self.sliders], dtype=env.commands.dtype)
        actions = self.policy.act(env) if self.policy is not None else torch.zeros(1, env.num_actions)
        _, reward, done, extras = env.step(actions)
        self.steps += 1
        self.last = {"reward": float(reward[0]), "done": bool(done[0]),
                     "terms": {k[8:]: float(v) for k, v in extras["log"].items() if k.startswith("/reward/")}}
        self._mirror()
        if self.steps % PANEL_EVERY == 0:
            self.panel.content = self.panel_text()

    def panel_text(self) -> str:
        s = self.env.state
        rows = "\n".join(f"| {n} | {q:+.2f} | {t:+.1f} |" for n, q, t in
                         zip(self.joint_names, s["q"][0].tolist(), s["torque"][0].tolist()))
        terms = ", ".join(f"{k} {v:+.3f}" for k, v in sorted(self.last.get("terms", {}).items()) if abs(v) > 1e-6)
        return (f"step {self.steps}, reward {self.last.get('reward', 0.0):+.4f}, trunk height {float(s['height'][0]):.3f} m\n\n"
                f"| joint | angle (rad) | torque (N m) |\n|---|---|---|\n{rows}\n\n**reward terms (this step):** {terms or '-'}")

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.env.reset()
        self.steps = 0
        self._mirror()

    def run(self, seconds: float | None = None) -> None:
        """mjviser's loop until Ctrl-C, or for `seconds` (then as if Ctrl-C: it stops the server)."""
        from mjviser import Viewer

        viewer = Viewer(self.model, self.data, step_fn=self.step, reset_fn=self.reset, server=self.server)
        timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT)) if seconds else None
        if timer:
            timer.daemon = True
            timer.start()
        try:
            viewer.run()
        finally:
            if timer:
                timer.cancel()
