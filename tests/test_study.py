"""The study end to end on a micro plan, resume after a kill, transfer, deployment, latents."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from genbot.study.plan import PLANS, load_plan
from genbot.study.report import bootstrap_fit, fit_power_law

from conftest import ROBOTS, shared_file

MICRO = replace(PLANS["tiny"], name="micro", expert_iterations=2, expert_envs=16, collect_steps=30, collect_envs=8,
                distill_epochs=1, eval_envs=4, eval_steps=100, test_robots={"quadruped": [20], "hexapod": [8], "humanoid": [31]},
                ood_scales=(0.6, 0.001))


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    from genbot.study.runner import run_study

    out = tmp_path_factory.mktemp("study")
    return out, run_study(MICRO, out, log=lambda m: None)


def test_every_stage_runs_and_writes_its_outputs(study):
    out, summary = study
    curves = {p["curve"] for p in summary["points"]}
    assert curves == {"C1", "C2", "C3", "C4", "C5", "C6", "C7", "C8"}
    for name in ("points.csv", "results.json", "scaling.png", "report.md", "plan.json"):
        assert (out / name).is_file(), name
    assert len(list((out / "experts").rglob("metrics.json"))) == 6
    assert len(list((out / "demos").glob("*.h5"))) == 6
    assert {p["x"] for p in summary["points"] if p["curve"] == "C4"} == {3.0, 6.0}
    assert set(summary["ood"]) == {"quadruped", "humanoid"}  # the restricted test robots
    assert all(math.isfinite(p["mean_return"]) for p in summary["points"])
    assert "Power-law fits" in (out / "report.md").read_text()


def test_resume_after_a_kill_redoes_nothing_finished(study, tmp_path):
    import shutil

    from genbot.study.runner import run_study

    out, _ = study
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    shutil.rmtree(copy / "students" / "all_1")  # a student killed before it finished
    for p in (copy / "evals").glob("all_1__*"):
        p.unlink()
    stamps = {p: p.stat().st_mtime_ns for p in list(copy.rglob("*.h5")) + list(copy.rglob("latest.pt")) + list((copy / "evals").glob("*.json"))}
    run_study(MICRO, copy, log=lambda m: None)
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())
    assert (copy / "students" / "all_1" / "best.pt").is_file()


def test_a_cached_evaluation_is_kept_only_under_its_own_protocol(tmp_path):
    from genbot.study.jobs import PROTOCOL_KEY, ZERO_ACTION, EvaluateTask, evaluate_task, read_evaluation

    out = tmp_path / "eval.json"
    task = EvaluateTask(ZERO_ACTION, "quadruped/0011", str(out), num_envs=2, seed=3, max_steps=20)
    assert evaluate_task(task)["status"] == "evaluated"
    assert evaluate_task(task)["status"] == "skipped (done)"
    record = read_evaluation(out)
    assert PROTOCOL_KEY not in record and record["mean_length"] <= 20
    for other in (replace(task, max_steps=30), replace(task, seed=4), replace(task, num_envs=3)):
        assert evaluate_task(other)["status"] == "evaluated"  # a stale number is never reused
        assert json.loads(out.read_text())[PROTOCOL_KEY] == other.protocol()
    legacy = {k: v for k, v in json.loads(out.read_text()).items() if k != PROTOCOL_KEY}
    out.write_text(json.dumps(legacy))  # cached before the protocol was written: not trusted
    assert evaluate_task(replace(task, num_envs=3))["status"] == "evaluated"


def test_power_law_fit_recovers_a_known_law():
    x = np.array([10.0, 20.0, 40.0, 80.0])
    a, b = fit_power_law(x, 3.0 * x**0.4)
    assert a == pytest.approx(3.0) and b == pytest.approx(0.4)
    points = {float(n): {f"r{i}": 3.0 * n**0.4 * (1 + 0.05 * ((i % 3) - 1)) for i in range(9)} for n in x}
    fit = bootstrap_fit(points)
    assert fit["b_ci95"][0] <= 0.4 <= fit["b_ci95"][1]


def test_user_plans_are_validated(tmp_path):
    from genbot.errors import GenbotError

    good = tmp_path / "p.json"
    good.write_text(json.dumps({"fractions": [0.1, 1.0], "pool_size": 3}))
    assert load_plan(str(good)).fractions == (0.1, 1.0)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"fractionz": [0.1]}))
    with pytest.raises(GenbotError, match="unknown field"):
        load_plan(str(bad))


def test_transfer_on_imported_urdfs(study):
    from genbot.deploy.transfer import GO2_KNEE_PRESET, transfer
    from genbot.generate.robot import restrict_joints
    from genbot.generate.importer import import_robot
    from genbot.policy.student import URMAPolicy

    out, _ = study
    policy = URMAPolicy(out / "students" / "all_1" / "best.pt")
    go2 = import_robot(str(shared_file(ROBOTS / "unitree_go2.urdf")))
    r = transfer(policy, go2, "go2", max_speed=0.8, limits=GO2_KNEE_PRESET[0], num_envs=4)
    assert math.isfinite(r.mean_return)
    limited = restrict_joints(go2, {"RR_calf_joint": 0.2})
    k = go2.description.joint_names.index("RR_calf_joint")
    width = limited.description.soft_upper[k] - limited.description.soft_lower[k]
    assert width == pytest.approx(0.2 * (go2.description.upper[k] - go2.description.lower[k]))
    assert not np.allclose(limited.joint_descriptors[k], go2.joint_descriptors[k])
    assert len(GO2_KNEE_PRESET) == 12
    h1 = import_robot(str(shared_file(ROBOTS / "unitree_h1.urdf")))
    assert math.isfinite(transfer(policy, h1, "h1", max_speed=0.5, num_envs=4).mean_return)


def test_deployment_loop_against_the_simulated_robot(study, tmp_path):
    from genbot.deploy.loop import ControlLoop, RobotState, SimulatedRobot
    from genbot.generate.importer import import_robot
    from genbot.policy.export import OnnxPolicyRunner, export_onnx
    from genbot.policy.student import URMAPolicy

    out, _ = study
    onnx_path = export_onnx(URMAPolicy(out / "students" / "all_1" / "best.pt").model, tmp_path / "p.onnx")
    robot = import_robot("quadruped/20")  # a restricted knee exercises the joint-limit layer
    sim = SimulatedRobot(robot)
    loop = ControlLoop(sim, OnnxPolicyRunner(onnx_path), robot, max_speed=0.8)
    report = loop.run(1.0, lambda t: np.array([2.0, 0.0, 0.0])).summary()
    assert report["steps"] == 50 and report["watchdog_holds"] == 0
    assert 15.0 < report["period_mean_ms"] < 30.0 and report["compute_p99_ms"] < 20.0
    assert np.isfinite(sim.data.qpos).all()

    class Stale(SimulatedRobot):
        def read_state(self) -> RobotState:
            state = super().read_state()
            state.stamp -= 1.0
            return state

    sent = []
    stale = Stale(robot)
    stale.send = lambda targets, kp, kd: sent.append(targets.copy())
    ControlLoop(stale, OnnxPolicyRunner(onnx_path), robot).run(0.1, lambda t: np.zeros(3), realtime=False)
    assert all(np.allclose(t, robot.description.nominal) for t in sent)
    nan_loop = ControlLoop(SimulatedRobot(robot), lambda d, o, g: np.full((1, o.shape[1]), np.nan), robot)
    assert nan_loop.run(0.1, lambda t: np.zeros(3), realtime=False).watchdog_holds == 5


def test_latent_figures_are_written(study, tmp_path):
    from genbot.analysis.latents import analyse
    from genbot.generate.importer import import_robot
    from genbot.generate.variants import parse_id
    from genbot.policy.student import URMAPolicy

    out, _ = study
    policy = URMAPolicy(out / "students" / "all_1" / "best.pt")
    ids = ["quadruped/0008", "quadruped/0120", "hexapod/0008", "hexapod/0200", "humanoid/0012", "humanoid/0300"]
    v = [parse_id(i) for i in ids]
    paths = analyse(policy.model, [import_robot(i) for i in ids], ids, [x.robot_class for x in v], [x.knees for x in v], tmp_path, ("pca", "tsne", "umap"))
    assert len(paths) == 6 and all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)
    data = np.load(tmp_path / "embeddings.npz")
    assert data["z_action"].shape == (6, 64) and data["action_latents_umap"].shape == (6, 2)


def test_the_cpu_quadruped_draw_is_stratified_and_on_the_right_side_of_the_split():
    from collections import Counter

    from genbot.generate import splits
    from genbot.generate.variants import enumerate_class
    from genbot.study.plan import CPU_QUADRUPED_TEST, CPU_QUADRUPED_TRAIN

    variants = enumerate_class("quadruped")
    pool, test = set(splits.training_pool("quadruped")), set(splits.test_set("quadruped"))
    assert set(CPU_QUADRUPED_TRAIN) <= pool and set(CPU_QUADRUPED_TEST) <= test
    assert len(set(CPU_QUADRUPED_TRAIN)) == 36 and len(set(CPU_QUADRUPED_TEST)) == 24 and CPU_QUADRUPED_TEST[0] == 8
    for draw in (CPU_QUADRUPED_TRAIN[:12], CPU_QUADRUPED_TRAIN[:24], CPU_QUADRUPED_TEST):
        kneed = [variants[i] for i in draw if variants[i].knees > 0]
        knees = Counter(v.knees for v in kneed)
        limits = Counter(v.joint_limit.factor for v in kneed)
        assert max(knees.values()) - min(knees.values()) <= 1 and set(knees) == {1, 2, 3}
        assert abs(limits[0.6] - limits[0.2]) <= 1 and sum(variants[i].knees == 0 for i in draw) == 1
        if draw is CPU_QUADRUPED_TEST:  # Table 8 holds only 5 unrestricted kneed quadrupeds: all are in
            assert limits[1.0] == sum(variants[i].knees > 0 and variants[i].joint_limit.factor == 1.0 for i in test) == 5
        else:
            assert max(limits.values()) - min(limits.values()) <= 1
