"""The locomotion MDP on real generated robots: shapes, determinism, rewards, limits, curriculum, resets."""

import math

import pytest
import torch

from genbot.envs import EnvConfig, LocomotionEnv
from genbot.envs import curriculum, rewards
from genbot.envs.state import read_state
from genbot.errors import GenbotError
from genbot.generate.importer import import_robot

from conftest import ROBOTS, shared_file


@pytest.fixture(scope="module")
def robots():
    return {rid: import_robot(rid) for rid in ("quadruped/8", "hexapod/8", "humanoid/12", "quadruped/20")}


def rollout(env, steps, seed=0):
    gen = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(steps):
        obs, reward, done, extras = env.step(torch.randn(env.num_envs, env.num_actions, generator=gen))
        out.append((obs["actor"].clone(), obs["critic"].clone(), reward.clone(), done.clone()))
    return out


def test_observation_layout_and_vecenv(robots):
    from rsl_rl.env import VecEnv

    for rid, feet in (("quadruped/8", 4), ("hexapod/8", 6), ("humanoid/12", 2)):
        env = LocomotionEnv(robots[rid], EnvConfig(num_envs=8))
        j = env.num_actions
        obs = env.get_observations()
        assert isinstance(env, VecEnv)
        assert obs["actor"].shape == (8, 3 * j + 9) and obs["critic"].shape == (8, 3 * j + 2 * feet + 13)
        urma = env.urma_observations()
        assert urma["joint_obs"].shape == (8, j, 3) and urma["general_obs"].shape == (8, 9)
        assert urma["joint_descriptors"].shape == (j, 18) and urma["general_constants"].shape == (11,)
        assert torch.isfinite(obs["critic"]).all()


def test_same_seed_same_rollout_on_cpu(robots):
    a = rollout(LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=16, seed=3, fixed_curriculum=1.0)), 60)
    b = rollout(LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=16, seed=3, fixed_curriculum=1.0)), 60)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            assert torch.equal(u, v)
    c = rollout(LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=16, seed=4, fixed_curriculum=1.0)), 5)
    assert not torch.equal(a[4][0], c[4][0])


@pytest.mark.parametrize("rid,cap", [("quadruped/8", 0.06), ("hexapod/8", 0.06), ("humanoid/12", 0.09)])
def test_reward_is_clipped_and_bounded_and_terms_logged(robots, rid, cap):
    env = LocomotionEnv(robots[rid], EnvConfig(num_envs=16, fixed_curriculum=1.0))
    gen = torch.Generator().manual_seed(0)
    for _ in range(30):
        _, reward, _, extras = env.step(0.3 * torch.randn(16, env.num_actions, generator=gen))
        assert (reward >= 0).all() and (reward <= cap + 1e-6).all()
    logged = {k.split("/")[-1] for k in extras["log"] if k.startswith("/reward/")}
    expected = {k for k, v in env.coefficients.items() if v != 0}
    assert logged == expected and {f"T{i}" for i in range(1, 19)} <= {k.split("_")[0] for k in logged}


def test_gait_log_reads_the_foot_pairs_at_any_curriculum(robots):
    env = LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=4, fixed_curriculum=0.0))
    hold = torch.zeros(4, env.num_actions)  # the nominal standing pose
    gait = lambda extras: [extras["log"][f"/gait/pair_airborne_{i}"] for i in range(2)]  # noqa: E731
    for _ in range(5):
        _, _, _, extras = env.step(hold)
    assert gait(extras) == [0.0, 0.0]
    env.sim.qpos[:, 2] += 0.5  # every robot half a metre up: both pairs in the air
    _, _, _, extras = env.step(hold)
    assert gait(extras) == [1.0, 1.0]
    assert extras["log"]["/reward/T15_symmetry"] == 0.0  # c = 0 weighs T15 out; the gait log still sees it


def test_a_full_weight_penalty_ignores_the_curriculum(robots):
    cfg = EnvConfig(num_envs=4, fixed_curriculum=0.0, full_weight_penalties=("T15_symmetry",))
    env = LocomotionEnv(robots["quadruped/8"], cfg)
    hold = torch.zeros(4, env.num_actions)
    env.sim.qpos[:, 2] += 0.5  # both foot pairs airborne in every env
    _, _, _, extras = env.step(hold)
    assert extras["log"]["/reward/T15_symmetry"] == pytest.approx(-0.5 * 0.02)  # full weight at c = 0
    assert extras["log"]["/reward/T4_roll_pitch_velocity"] == 0.0  # every other penalty still scales with c
    with pytest.raises(GenbotError, match="full-weight penalty 'T1_xy_tracking'"):
        LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=2, full_weight_penalties=("T1_xy_tracking",)))


def test_presets_differ_as_documented():
    paper, released = rewards.coefficients("paper", "quadruped"), rewards.coefficients("released", "quadruped")
    assert paper["T10_joint_torque"] == 2.4e-4 and released["T10_joint_torque"] == 2.4e-3
    assert paper["stand_still"] == 0 and released["stand_still"] == 5.0 and released["T17_feet_force"] == 0
    assert rewards.coefficients("paper", "humanoid")["T1_xy_tracking"] == 3.0
    assert rewards.coefficients("paper", "hexapod", {"T5_roll_pitch_angle": 1.0})["T5_roll_pitch_angle"] == 1.0


def test_software_knee_limit_layer(robots):
    robot = robots["quadruped/20"]  # front-left knee restricted to 0.6 of its range
    env = LocomotionEnv(robot, EnvConfig(num_envs=2, fixed_curriculum=0.0))
    k = robot.description.joint_names.index("front_left_knee_joint")
    lo, hi = env.scene.soft_lower[k].item(), env.scene.soft_upper[k].item()
    assert hi - lo == pytest.approx(0.6 * (robot.description.upper[k] - robot.description.lower[k]))
    actions = torch.zeros(2, env.num_actions)
    actions[:, k] = 10.0  # far beyond the restricted range
    env.step(actions)
    assert env.sim.ctrl[0, k].item() == pytest.approx(hi, abs=1e-6)
    # Push the measured knee angle outside: the next step uses the high gains Kp 60 / Kd 1.
    env.sim.qpos[:, env.scene.qpos_adr[k]] = hi + 0.3
    env.sim.forward()
    env._state = read_state(env)
    env.step(torch.zeros(2, env.num_actions))
    gain, bias = env.sim.param("actuator_gainprm"), env.sim.param("actuator_biasprm")
    assert gain[0, k, 0].item() == pytest.approx(60.0) and bias[0, k, 2].item() == pytest.approx(-1.0)
    other = robot.description.joint_names.index("front_right_knee_joint")
    assert gain[0, other, 0].item() == pytest.approx(20.0)


def test_curriculum_is_per_env(robots):
    env = LocomotionEnv(robots["hexapod/8"], EnvConfig(num_envs=3))
    env.curriculum[:] = 0.5
    env.episode_steps[:] = 1000
    env.tracking_error_sum[:] = torch.tensor([0.1, 0.9, 0.1]) * 1000
    truncated = torch.tensor([True, True, False])
    curriculum.update(env, torch.arange(3), truncated)
    assert env.curriculum.tolist() == pytest.approx([0.51, 0.49, 0.49])


def test_staggered_episodes_time_out_apart_and_judge_the_steps_they_ran(robots):
    env = LocomotionEnv(robots["hexapod/8"], EnvConfig(num_envs=64, episode_length=50, fixed_curriculum=0.0))
    env.stagger_episodes()
    clocks = env.episode_length_buf.clone()
    assert clocks.min() >= 0 and clocks.max() < 50 and len(clocks.unique()) > 20
    first_timeout = torch.full((64,), -1)
    for i in range(50):
        _, _, done, extras = env.step(torch.zeros(64, env.num_actions))
        first_timeout[(first_timeout < 0) & extras["time_outs"]] = i + 1
    ran = first_timeout >= 0
    assert len(first_timeout[ran].unique()) > 10  # time-outs spread over the steps, not one burst
    assert (first_timeout[ran] == 50 - clocks[ran]).all()
    env = LocomotionEnv(robots["hexapod/8"], EnvConfig(num_envs=2, episode_length=50))
    env.curriculum[:] = 0.5
    env.episode_length_buf[:] = 50
    env.episode_steps[:] = 10  # a staggered first episode: 10 steps ran, error 0.3 m/s on each
    env.tracking_error_sum[:] = 0.3 * 10
    curriculum.update(env, torch.arange(2), torch.tensor([True, True]))
    assert env.curriculum.tolist() == pytest.approx([0.51, 0.51])


def test_terminations_truncations_and_nonfinite_resets(robots):
    env = LocomotionEnv(robots["humanoid/12"], EnvConfig(num_envs=4, fixed_curriculum=0.0))
    fell = False
    for _ in range(100):  # a humanoid with zero actions on Kp 60 falls within 2 s
        _, _, done, extras = env.step(torch.zeros(4, env.num_actions))
        fell |= bool((done & ~extras["time_outs"]).any())
    assert fell
    env = LocomotionEnv(robots["hexapod/8"], EnvConfig(num_envs=4, episode_length=20, fixed_curriculum=0.0))
    for i in range(20):
        _, _, done, extras = env.step(torch.zeros(4, env.num_actions))
    assert done.all() and extras["time_outs"].all() and (env.episode_length_buf == 0).all()
    env.sim.qvel[1, 0] = math.nan
    obs, reward, done, extras = env.step(torch.zeros(4, env.num_actions))
    assert done[1] and not extras["time_outs"][1] and env.nonfinite_resets == 1
    assert torch.isfinite(obs["critic"]).all() and torch.isfinite(env.sim.qvel).all()


def test_randomization_follows_the_curriculum(robots):
    env = LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=64, fixed_curriculum=1.0))
    friction = env.sim.param("geom_friction")[:, 0, 0]
    gravity = env.sim.param("opt.gravity")[:, 2]
    mass = env.sim.param("body_mass")[:, env.scene.trunk]
    # The robot's material U(0.05, 2.0) averaged with the ground's 1.0, as the paper's simulator does.
    assert friction.min() >= 0.525 and friction.max() <= 1.5 and friction.std() > 0.1
    assert (env.sim.param("geom_friction")[:, :, 0] == friction[:, None]).all()  # floor and robot agree
    assert (env.sim.param("pair_friction")[:, :, :2] == friction[:, None, None]).all()  # and the floor's pairs
    damping = env.sim.param("geom_solref")[:, 0, 1]
    assert damping.min() >= 0.75 and damping.max() <= 1.0 and damping.std() > 0.03  # restitution e/2 in [0, 0.5]
    assert gravity.min() >= -10.81 and gravity.max() <= -8.81 and gravity.std() > 0.2
    assert (mass - 6.921).abs().max() <= 2.0 + 1e-9 and mass.std() > 0.5
    assert env.dr.motor_strength.min() >= 0.5 and env.dr.motor_strength.max() <= 1.5
    calm = LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=8, fixed_curriculum=0.0))
    assert torch.allclose(calm.sim.param("opt.gravity")[:, 2], torch.tensor(-9.81, dtype=torch.float64), atol=1e-5)
    assert torch.all(calm.dr.p_factor == 1.0) and not calm.dr.delayed.any()
    assert (env.commands.abs() <= 1).all()


def test_critic_can_see_the_randomization_draws_the_sim_holds(robots):
    plain = LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=32, fixed_curriculum=1.0))
    env = LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=32, fixed_curriculum=1.0, critic_randomization=True))
    j = env.num_actions
    for e in (plain, env):
        e.step(torch.zeros(32, j))
    obs, base = env.get_observations(), plain.get_observations()
    assert torch.equal(obs["actor"], base["actor"]) and obs["critic"].shape[1] == base["critic"].shape[1] + 3 * j + 5
    extra = obs["critic"][:, base["critic"].shape[1]:]
    assert torch.equal(obs["critic"][:, : base["critic"].shape[1]], base["critic"])  # the paper's critic, then the draws
    dr = env.dr
    assert torch.allclose(extra[:, :j] + 1, dr.motor_strength * dr.p_factor)  # the gain the PD law applies
    friction = env.sim.param("pair_friction")[:, 0, 0].float()
    assert torch.allclose(extra[:, 3 * j] + 1, friction)  # the contact friction the floor pairs hold
    gravity = env.sim.param("opt.gravity")[:, 2].float()
    assert torch.allclose(extra[:, 3 * j + 3] - 9.81, gravity, atol=1e-5)
    mass = env.sim.param("body_mass")[:, env.scene.trunk].float()
    assert torch.allclose(extra[:, 3 * j + 2] * 2 + dr.base_mass, mass, atol=1e-4)


def test_start_pose_scales_the_nominal_angles(robots):
    env = LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=64, fixed_curriculum=1.0))
    nominal = env.scene.nominal
    ratio = env._state["q"] / nominal  # every quadruped/8 joint has a non-zero nominal angle
    assert ratio.min() >= 0.5 - 1e-4 and ratio.max() <= 1.5 + 1e-4 and ratio.std() > 0.2
    calm = LocomotionEnv(robots["humanoid/12"], EnvConfig(num_envs=4, fixed_curriculum=1.0))
    zero = calm.scene.nominal == 0
    assert zero.any() and (calm._state["q"][:, zero].abs() < 1e-6).all()


def test_observation_dropout_really_drops(robots):
    from genbot.envs import RandomizationConfig

    cfg = EnvConfig(num_envs=32, fixed_curriculum=1.0, randomization=RandomizationConfig(joint_dropout_chance=0.5))
    env = LocomotionEnv(robots["quadruped/8"], cfg)
    obs = env.step(torch.ones(32, env.num_actions))[0]["actor"]
    j = env.num_actions
    zero_pos = (obs[:, :j] == 0).float().mean()
    assert 0.3 < zero_pos < 0.7


def test_rsl_rl_ppo_runs_on_the_env(robots, tmp_path):
    from rsl_rl.runners import OnPolicyRunner

    env = LocomotionEnv(robots["quadruped/8"], EnvConfig(num_envs=16))
    cfg = {
        "num_steps_per_env": 8, "save_interval": 10, "obs_groups": {"actor": ["actor"], "critic": ["critic"]},
        "algorithm": {"class_name": "PPO", "num_learning_epochs": 1, "num_mini_batches": 2, "learning_rate": 1e-3},
        "actor": {"class_name": "MLPModel", "hidden_dims": [32], "distribution_cfg": {"class_name": "GaussianDistribution"}},
        "critic": {"class_name": "MLPModel", "hidden_dims": [32]},
    }
    runner = OnPolicyRunner(env, cfg, log_dir=None, device="cpu")
    before = [p.detach().clone() for p in runner.alg.actor.parameters()]
    runner.learn(2)
    assert any(not torch.equal(a, b) for a, b in zip(before, runner.alg.actor.parameters()))


@pytest.mark.parametrize("rid", ["quadruped/8", "humanoid/12", "unitree_go2.urdf"])
def test_floor_pairs_simulate_exactly_what_the_broadphase_does(robots, rid):
    """The scene's explicit floor pairs (and their randomised friction and restitution) reproduce
    the broadphase's contacts bit for bit; self-colliding robots (the humanoid, the imported Go2,
    whose geoms have no names) keep their self-collisions in the broadphase."""
    robot = robots[rid] if "/" in rid else import_robot(str(shared_file(ROBOTS / rid)))
    envs = [LocomotionEnv(robot, EnvConfig(num_envs=16, seed=5, fixed_curriculum=1.0, floor_pairs=p)) for p in (True, False)]
    model = envs[0].scene.model
    assert envs[1].scene.model.npair == 0 and len(set(model.pair_geom2)) == model.npair > 0  # one pair per robot geom
    assert (model.geom_contype != 0).any() == (rid != "quadruped/8")
    gen = torch.Generator().manual_seed(0)
    for _ in range(100):
        actions = 0.5 * torch.randn(16, envs[0].num_actions, generator=gen)
        (_, r0, d0, _), (_, r1, d1, _) = (env.step(actions) for env in envs)
    assert torch.equal(envs[0].sim.qpos, envs[1].sim.qpos) and torch.equal(r0, r1) and torch.equal(d0, d1)
