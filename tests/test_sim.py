"""Both physics backends behind one interface; CPU-vs-Warp parity (Warp on its CPU device)."""

import pytest
import torch

from genbot.envs import EnvConfig, LocomotionEnv
from genbot.envs.scene import build_scene
from genbot.generate.importer import import_robot
from genbot.sim import make_sim

pytest.importorskip("mujoco_warp")
PARITY_STEPS = 40  # 0.2 s of contact-rich standing: float32 Warp vs float64 C stay within 1 mm


@pytest.fixture(scope="module")
def scene():
    return build_scene(import_robot("quadruped/8"))


def test_param_fields_are_per_env_on_both_backends(scene):
    for backend in ("cpu", "warp"):
        sim = make_sim(scene.model, 3, backend, "cpu")
        gravity = sim.param("opt.gravity")
        gravity[1, 2] = -5.0
        assert gravity.shape == (3, 3) and sim.param("opt.gravity")[0, 2] == pytest.approx(-9.81)
        assert sim.param("body_mass").shape == (3, scene.model.nbody)
        assert sim.param("pair_friction").shape == (3, scene.model.npair, 5) and scene.model.npair > 0  # the floor's pairs


@pytest.mark.slow
def test_cpu_and_warp_agree_on_a_short_rollout(scene):
    sims = {b: make_sim(scene.model, 4, b, "cpu") for b in ("cpu", "warp")}
    for sim in sims.values():
        sim.ctrl[:] = scene.nominal.to(sim.ctrl.dtype)
        sim.param("opt.gravity")[2, 2] = -8.81  # one world with its own gravity
        sim.qvel[3, 0] = 0.5  # one world pushed
        sim.forward()
    for _ in range(PARITY_STEPS // 4):
        for sim in sims.values():
            sim.step(4)
    cpu, warp = sims["cpu"], sims["warp"]
    torch.testing.assert_close(warp.qpos.double(), cpu.qpos, atol=1e-3, rtol=0)
    torch.testing.assert_close(warp.qvel.double(), cpu.qvel, atol=2e-2, rtol=0)
    assert cpu.qpos[2, 2] != cpu.qpos[0, 2]  # the per-world gravity really acted


@pytest.mark.slow
def test_environment_runs_on_warp():
    env = LocomotionEnv(import_robot("hexapod/8"), EnvConfig(num_envs=4, backend="warp", fixed_curriculum=1.0))
    for _ in range(5):
        obs, reward, done, extras = env.step(torch.zeros(4, env.num_actions))
    assert torch.isfinite(obs["critic"]).all() and torch.isfinite(reward).all()


@pytest.mark.parametrize("backend", ["cpu", "warp"])
def test_the_env_state_is_a_snapshot_of_its_step(backend):
    """Warp's buffers are float32 on the env's device, so a careless read would alias them: the next
    physics step would then rewrite the last step's joint velocities (and so T9's accelerations)."""
    env = LocomotionEnv(import_robot("quadruped/8"), EnvConfig(num_envs=4, backend=backend, fixed_curriculum=0.0))
    env.step(torch.zeros(4, env.num_actions))
    state = env.state
    kept = {k: v.clone() for k, v in state.items()}
    env.sim.ctrl[:] = 1.0
    env.sim.step(8)
    assert all(torch.equal(state[k], kept[k]) for k in state)
    assert not torch.equal(env.sim.qvel[:, 6:].float(), kept["qd"])  # the simulation did move on
