"""Online distillation (DAgger) in a small real run: a real expert labels a real URMA's rollouts."""

import json
from dataclasses import replace

import pytest
import torch

from genbot.distill.online import dagger
from genbot.distill.config import DaggerConfig
from genbot.envs import EnvConfig, LocomotionEnv
from genbot.errors import GenbotError
from genbot.experts.config import expert_config
from genbot.experts.policy import ExpertPolicy
from genbot.experts.train import train_expert
from genbot.generate.importer import import_robot
from genbot.policy.student import URMAPolicy
from genbot.policy.urma import URMA
from genbot.policy.config import URMA_PRESETS


def imitation_error(student, expert, robot) -> float:
    env = LocomotionEnv(robot, EnvConfig(num_envs=32, seed=123, fixed_curriculum=1.0))
    errors = []
    for _ in range(20):
        target = expert.act(env)
        errors.append(float(((student.act(env) - target) ** 2).mean()))
        env.step(target)
    return sum(errors) / len(errors)


def test_dagger_student_learns_to_imitate_its_expert(tmp_path):
    robot = import_robot("quadruped/8")
    run = tmp_path / "expert"
    tiny = dict(num_envs=16, num_steps_per_env=8, hidden_dims=(32, 32), save_interval=2)
    train_expert(robot, run, expert_config("cpu", **tiny), iterations=2, robot_source="quadruped/8")
    expert = ExpertPolicy(run)
    cfg = DaggerConfig(rounds=4, num_envs=16, steps_per_round=20, beta_rounds=2, passes=8.0, batch_size=64, accumulation=2,
                       eval_every=2, eval_envs=4, model=URMA_PRESETS["tiny"])
    metrics = dagger([("quadruped/8", robot)], [expert], tmp_path / "student", cfg)
    rows = [json.loads(line) for line in (tmp_path / "student" / "progress.jsonl").read_text().splitlines()]
    assert [r["beta"] for r in rows] == [1.0, 0.5, 0.0, 0.0]
    assert [r["samples"] for r in rows] == [320, 640, 960, 1280]
    assert "val_return" in rows[1] and "val_return" in rows[3] and "val_return" not in rows[0]
    assert metrics["best_val_return"] == max(rows[1]["val_return"], rows[3]["val_return"])
    student = URMAPolicy(tmp_path / "student" / "best.pt")
    assert student.state["method"] == "dagger" and student.state["robots"] == ["quadruped/8"]
    torch.manual_seed(0)
    fresh = URMAPolicy.__new__(URMAPolicy)
    fresh.model, fresh.device = URMA(URMA_PRESETS["tiny"]).eval(), "cpu"
    assert imitation_error(student, expert, robot) < 0.5 * imitation_error(fresh, expert, robot)


def test_a_warm_started_dagger_begins_where_its_student_stopped(tmp_path):
    robot = import_robot("quadruped/8")
    run = tmp_path / "expert"
    train_expert(robot, run, expert_config("cpu", num_envs=16, num_steps_per_env=8, hidden_dims=(32, 32), save_interval=2),
                 iterations=2, robot_source="quadruped/8")
    expert = ExpertPolicy(run)
    cfg = DaggerConfig(rounds=3, num_envs=16, steps_per_round=20, beta_rounds=1, passes=8.0, batch_size=64, accumulation=2,
                       eval_every=3, eval_envs=4, model=URMA_PRESETS["tiny"])
    cold = dagger([("quadruped/8", robot)], [expert], tmp_path / "cold", cfg)
    warm_cfg = replace(cfg, rounds=1, beta_rounds=0)
    warm = dagger([("quadruped/8", robot)], [expert], tmp_path / "warm", warm_cfg, init=tmp_path / "cold" / "best.pt")
    assert warm["history"][0]["beta"] == 0.0  # the warm student drives from the first round
    assert warm["history"][0]["loss"] < 0.5 * cold["history"][0]["loss"]
    assert URMAPolicy(tmp_path / "warm" / "best.pt").state["warm_start"] == str(tmp_path / "cold" / "best.pt")
    with pytest.raises(GenbotError, match="warm start"):
        dagger([("quadruped/8", robot)], [expert], tmp_path / "other", replace(warm_cfg, model=URMA_PRESETS["cpu"]),
               init=tmp_path / "cold" / "best.pt")
    assert not (tmp_path / "other").exists()  # refused before anything is written
