"""The observation contract (`genbot.spec`): the env, the deployment loop and an ONNX round trip read
the same state as the same numbers."""

import json

import mujoco
import numpy as np
import torch

from genbot import spec
from genbot.deploy.loop import ControlLoop, SimulatedRobot
from genbot.envs import EnvConfig, LocomotionEnv
from genbot.generate.importer import import_robot
from genbot.policy.export import OnnxPolicyRunner, export_onnx
from genbot.policy.urma import URMA
from genbot.policy.config import URMA_PRESETS


def test_env_deploy_loop_and_onnx_agree_on_one_state(tmp_path):
    robot = import_robot("quadruped/8")
    # Curriculum 0: no observation noise or dropout, so the env observes its exact state.
    env = LocomotionEnv(robot, EnvConfig(num_envs=1, seed=3, fixed_curriculum=0.0))
    generator = torch.Generator().manual_seed(0)
    for _ in range(15):
        env.step(torch.randn(1, env.num_actions, generator=generator))
    urma = env.urma_observations()

    sim = SimulatedRobot(robot)
    sim.data.qpos[:] = env.sim.qpos[0].double().cpu().numpy()
    sim.data.qvel[:] = env.sim.qvel[0].double().cpu().numpy()
    mujoco.mj_forward(sim.model, sim.data)
    loop = ControlLoop(sim, lambda *a: None, robot)
    loop.previous = env.actions[0].numpy().astype(np.float32)
    joint_obs, general = loop.observe(sim.read_state(), env.commands[0].numpy())

    np.testing.assert_allclose(joint_obs, urma["joint_obs"][0].numpy(), atol=1e-6)
    env_general = spec.general_obs(urma["general_obs"], urma["general_constants"])[0].numpy()
    np.testing.assert_allclose(general, env_general, atol=1e-6)
    assert joint_obs.shape == (env.num_actions, spec.JOINT_OBS_DIM) and general.shape == (spec.GENERAL_DIM,)

    torch.manual_seed(0)
    model = URMA(URMA_PRESETS["tiny"]).eval()
    path = export_onnx(model, tmp_path / "urma.onnx")
    runner = OnnxPolicyRunner(path)
    assert json.loads(runner.metadata["observation_layout"]) == spec.layout()
    d = robot.joint_descriptors[None].astype(np.float32)
    onnx_actions = runner(d, joint_obs[None], general[None])
    with torch.no_grad():
        torch_actions = model(torch.from_numpy(d[0]), urma["joint_obs"], torch.from_numpy(env_general[None])).numpy()
    np.testing.assert_allclose(onnx_actions, torch_actions, atol=1e-5)


def test_contract_sizes_and_the_joint_limit_layer_on_numpy_and_torch():
    assert (spec.DESCRIPTOR_DIM, spec.JOINT_OBS_DIM, spec.GENERAL_VARYING_DIM, spec.GENERAL_CONSTANT_DIM) == (18, 3, 9, 11)
    q = np.array([0.0, 1.2, -1.2])
    args = (np.array([0.5, 0.5, -2.0]), np.full(3, -1.0), np.full(3, 1.0), np.array([False, True, True]), np.full(3, 20.0), np.full(3, 0.5))
    target, kp, kd = spec.apply_joint_limits(q, *args)
    np.testing.assert_array_equal(target, [0.5, 0.5, -1.0])
    np.testing.assert_array_equal(kp, [20.0, spec.HIGH_GAIN_KP, spec.HIGH_GAIN_KP])
    t_target, t_kp, _ = spec.apply_joint_limits(torch.tensor(q), *(torch.tensor(a) for a in args))
    np.testing.assert_array_equal(t_target.numpy(), target)
    np.testing.assert_array_equal(t_kp.numpy(), kp)
    assert spec.clip_actions(np.array([20.0, -20.0])).tolist() == [spec.ACTION_CLIP, -spec.ACTION_CLIP]
