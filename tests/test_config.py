"""The config tree (issue 28): typed `--set`, config.json read back as the same dataclasses, and a
run's MDP carried into its evaluation with the protocol on top."""

import json
import subprocess
import sys
from dataclasses import asdict, replace

import pytest

from genbot.config import apply_sets, from_dict
from genbot.envs import EnvConfig
from genbot.errors import GenbotError
from genbot.experts.config import expert_config
from genbot.experts.run_config import RETIRED_ENV_FIELDS, env_config_from


def test_set_is_typed_against_the_dataclasses():
    trees = apply_sets({"env": EnvConfig(), "expert": expert_config("cpu")},
                       ["env.randomization.action_delay_chance=0.5", "expert.hidden_dims=[64, 32]", "env.reward_preset=released",
                        'env.reward_overrides={"T1_xy_tracking": 2}', "env.fixed_curriculum=null"])
    assert trees["env"].randomization.action_delay_chance == 0.5 and trees["expert"].hidden_dims == (64, 32)
    assert trees["env"].reward_preset == "released" and trees["env"].reward_overrides == {"T1_xy_tracking": 2.0}
    for bad, needle in [("env.bogus=1", "no field 'bogus' in EnvConfig"), ('env.episode_length="long"', "expected an integer"),
                        ("env.randomization.motor_strength=[1]", "2 values"), ("ppo.learning_rate=1", "unknown config 'ppo'"),
                        ("env.floor_pairs=1", "true or false"), ("env.physics_dt=nan", "expected a finite number"),
                        ("env", "path.to.field=JSON"), ("env.seed.x=1", "not a group"), ("env=1", "name a field")]:
        with pytest.raises(GenbotError, match=needle):
            apply_sets({"env": EnvConfig(), "expert": expert_config("cpu")}, [bad])


def test_config_json_reads_back_as_the_same_tree():
    cfg = replace(EnvConfig(), num_envs=7, full_weight_penalties=("T15_symmetry",), fixed_curriculum=0.5)
    cfg = replace(cfg, randomization=replace(cfg.randomization, motor_strength=(0.8, 1.2)))
    assert env_config_from({"env": json.loads(json.dumps(asdict(cfg)))}) == cfg
    old = {k: v for k, v in asdict(EnvConfig()).items() if k != "randomization"} | RETIRED_ENV_FIELDS  # a run from before
    assert env_config_from({"env": old}) == EnvConfig()
    with pytest.raises(GenbotError, match="action_clip"):
        env_config_from({"env": {**old, "action_clip": 5.0}})
    with pytest.raises(GenbotError, match="no such field"):
        from_dict(EnvConfig, {"bogus": 1})


def genbot(*args, cwd):
    return subprocess.run([sys.executable, "-m", "genbot.cli", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.slow
def test_an_mdp_override_carries_into_evaluation_and_a_reward_override_does_not(tmp_path):
    from genbot.experts.evaluate import evaluate
    from genbot.experts.policy import ExpertPolicy
    from genbot.generate.importer import import_robot

    r = genbot("train-expert", "quadruped/8", "--iterations", "2", "--envs", "16", "--out", "run",
               "--set", "env.randomization.action_delay_chance=0.5", "--set", 'env.reward_overrides={"T1_xy_tracking": 5.0}',
               "--set", "expert.learning_rate=0.0005", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    run = json.loads((tmp_path / "run/config.json").read_text())
    assert run["env"]["randomization"]["action_delay_chance"] == 0.5 and run["env"]["reward_overrides"] == {"T1_xy_tracking": 5.0}
    assert run["expert"]["learning_rate"] == 0.0005
    r = genbot("evaluate", "run", "quadruped/8", "--envs", "8", "--json", "eval.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    evaluated = json.loads((tmp_path / "eval.json").read_text())["results"][0]["config"]
    assert evaluated["randomization"]["action_delay_chance"] == 0.5  # the run's MDP
    assert evaluated["reward_preset"] == "paper" and evaluated["reward_overrides"] == {} and evaluated["fixed_curriculum"] == 1.0
    policy, robot = ExpertPolicy(tmp_path / "run"), import_robot("quadruped/8")
    same_reward = evaluate(policy, robot, "q8", num_envs=8, env_config=replace(policy.env_config, reward_overrides={}))
    assert evaluate(policy, robot, "q8", num_envs=8).mean_return == same_reward.mean_return
    r = genbot("evaluate", "run", "quadruped/8", "--envs", "8", "--set", "env.bogus=1", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [r.stderr.strip()] and "bogus" in r.stderr
    r = genbot("train-expert", "quadruped/8", "--out", "run2", "--set", "env.num_envs=8", cwd=tmp_path)
    assert r.returncode == 2 and "expert.num_envs" in r.stderr and not (tmp_path / "run2").exists()
