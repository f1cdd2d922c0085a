"""The count study on a zoo (issue 25): experts added one by one, the gate, students stored with their
evaluations, and a report rebuilt from the zoo alone."""

import json
import subprocess
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest

from genbot.errors import GenbotError
from genbot.study.campaign.design import CurveStudent, design, distill_config, draw_subsets, schedule_mismatch, training_order
from genbot.study.campaign.experts import tidy_states
from genbot.study.campaign.report import bootstrap, by_trait, gate_by_knees, shown_knees, verdict
from genbot.study.plan import COUNT_PLANS, CountPlan, load_plan

from conftest import ROBOTS

MINI = {
    "name": "mini", "train": [11, 179], "test": [8, 71], "counts": [1, 2], "seeds": 2, "data_counts": [2], "gate": -100,
    "expert_iterations": 2, "expert_envs": 32, "expert_eval_envs": 8, "collect_steps": 40, "collect_envs": 16,
    "distill_epochs": 1, "distill_min_robot_epochs": 1, "distill_buffer_slices": 4, "model": "tiny", "eval_envs": 8, "eval_steps": 100,
}


def genbot(*args, cwd):
    return subprocess.run([sys.executable, "-m", "genbot.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_subsets_are_disjoint_blocks_that_stay_fixed_as_the_zoo_grows():
    pool = [f"quadruped/{i:04d}" for i in COUNT_PLANS["cpu-quadruped"].train]
    assert draw_subsets(pool[:12], 3, 3, 0) == draw_subsets(pool[:30], 3, 3, 0) == [tuple(pool[0:3]), tuple(pool[3:6]), tuple(pool[6:9])]
    assert draw_subsets(pool[:12], 12, 3, 0) == [tuple(pool[:12])]  # the full pool: one student
    assert draw_subsets(pool[:5], 6, 3, 0) == []
    drawn = draw_subsets(pool[:20], 12, 3, 0)  # 3 x 12 > 20: a seeded draw, all different
    assert len(set(drawn)) == 3 and all(len(set(s)) == 12 for s in drawn)
    plan = CountPlan(name="x", counts=(1, 3, 6, 12, 24), data_counts=(1, 3, 6))
    students = design(plan, pool[:12])
    assert [s.name for s in students if s.curve == "C2"] == ["n01-s0", "n01-s1", "n01-s2", "n03-s0", "n03-s1", "n03-s2",
                                                              "n06-s0", "n06-s1", "n06-s2", "n12-s0"]
    c8 = [s for s in students if s.curve == "C8"]
    assert [(s.count, s.data_fraction) for s in c8] == [(3, 1 / 3), (6, 1 / 6)] and c8[0].robots == tuple(pool[:3])
    # trained seed 0 of every count first (a stop leaves a whole curve), then C8, then the other seeds
    assert [s.name for s in training_order(students)] == ["n01-s0", "n03-s0", "n06-s0", "n12-s0", "data-n03", "data-n06",
                                                           "n01-s1", "n03-s1", "n06-s1", "n01-s2", "n03-s2", "n06-s2"]
    a, b = CurveStudent("C2", 1, 0, ("a",)), CurveStudent("C2", 1, 0, ("b",))
    assert a.key(plan) != b.key(plan) and a.key(plan) != a.key(replace(plan, distill_epochs=9))  # robots and schedule
    assert a.key(plan) != a.key(replace(plan, seed=1)) != a.key(replace(plan, model="paper"))  # the whole distill config
    assert a.key(plan) == CurveStudent("C2", 1, 0, ("a",)).key(CountPlan(name="x", counts=(1, 3, 6, 12, 24), data_counts=(1, 3, 6)))


def test_trained_subsets_stand_when_a_second_chance_passes_and_the_pool_grows():
    """Five passed experts gave seeded draws for 4 robots; then a below-gate expert early in the plan
    order passes its second chance and a sixth joins. The students already trained keep their
    subsets (their robots still pass); the new seeds avoid them; without them the design moves."""
    pool = [f"quadruped/{i:04d}" for i in COUNT_PLANS["cpu-quadruped"].train]
    five = [pool[0], *pool[2:6]]  # pool[1] below the gate
    before = draw_subsets(five, 4, 3, 0)
    six = [*pool[:6]]  # pool[1] passed its second chance
    kept = [before[0], before[1], None]
    after = draw_subsets(six, 4, 3, 0, kept)
    assert after[:2] == before[:2] and after[2] not in before[:2] and len(set(after[2])) == 4
    assert draw_subsets(six, 4, 3, 0)[:2] != before[:2]  # what the kept subsets prevent
    assert draw_subsets(six, 2, 3, 0, [None, ("quadruped/0274", "quadruped/0025")])[0] == tuple(six[:2])
    blocks = draw_subsets(six, 2, 3, 0, [None, tuple(six[:2])])  # a block another seed holds is drawn anew
    assert blocks[1] == tuple(six[:2]) and len(set(blocks)) == 3
    gone = draw_subsets(five, 2, 3, 0, [("quadruped/0011", "quadruped/0999")])  # a robot that no longer passes
    assert gone[0] == tuple(five[:2])
    plan = CountPlan(name="x", counts=(4,), data_counts=(3,), seeds=3)
    students = design(plan, six, {"n04-s0": before[0], "n04-s1": before[1], "data-n03": tuple(five[:3])})
    assert [s.robots for s in students if s.curve == "C2"][:2] == before[:2] and students[-1].robots == tuple(five[:3])


def test_the_fit_sees_a_rising_curve_and_a_flat_one():
    rng = np.random.default_rng(0)
    robots = rng.uniform(0.5, 1.5, 24)  # per-robot difficulty, shared by every count
    rising = {n: np.array([robots * 5 * n ** 0.3 + rng.normal(0, 0.2, 24) for _ in range(3)]) for n in (1, 3, 6, 12)}
    fit = bootstrap(rising, 0)
    assert 0.2 < fit["b"] < 0.4 and fit["b_ci95"][0] > 0 and verdict(fit, [1, 3, 6, 12], 12).startswith("rises")
    assert fit["margin_ci95"][0] > 0
    flat = {n: np.array([robots * 5 + rng.normal(0, 0.2, 24) for _ in range(3)]) for n in (1, 3, 6, 12)}
    assert verdict(bootstrap(flat, 0), [1, 3, 6, 12], 12).startswith("flat")
    assert verdict(bootstrap({1: rising[1], 3: rising[3]}, 0), [1, 3], 3).startswith("inconclusive")


def test_test_returns_are_grouped_by_trait_beside_the_pool_that_shares_it():
    per_robot = [{"robot": r, "knees": k, "limit": lim, "zero_action": 0.1, "n3": v, "n1": v / 2, "n3_fall_fraction": 0.5}
                 for r, k, lim, v in [("a", 1, "none", 20.0), ("b", 1, "front_left_0.2", 10.0), ("c", 2, "rear_left_0.6", 2.0)]]
    pool = [{"knees": 1, "limit": "none"}, {"knees": 1, "limit": "none"}, {"knees": 3, "limit": "rear_left_0.6"}]
    groups = {(g["trait"], g["value"]): g for g in by_trait(per_robot, pool)}
    assert groups[("knees", 1)] == {"trait": "knees", "value": 1, "test_robots": 2, "passed_experts": 2, "zero_action": 0.1,
                                    "n3": 15.0, "n1": 7.5}
    assert groups[("knees", 2)]["passed_experts"] == 0 and groups[("knees", 2)]["n3"] == 2.0  # a knee count the pool never shows
    assert groups[("knee limit", "limited")]["test_robots"] == 2 and groups[("knee limit", "limited")]["passed_experts"] == 1
    assert set(groups) == {("knees", 1), ("knees", 2), ("knee limit", "none"), ("knee limit", "limited")}


def test_the_gate_is_read_by_knee_count_and_by_the_curriculum_training_reached():
    experts = [{"knees": 1, "passed": True, "final_curriculum": 0.95}, {"knees": 3, "passed": True, "final_curriculum": 0.98},
               {"knees": 3, "passed": False, "final_curriculum": 0.29}, {"knees": 3, "passed": False, "final_curriculum": 0.68},
               {"knees": 1, "passed": False, "final_curriculum": None}]  # an entry from before the field: counted, not spanned
    assert gate_by_knees(experts) == (" Passed of trained by knee count: 1: 1 of 2, 3: 1 of 3. Their training curriculum ended at "
                                      "c = 0.95-0.98 for those that passed and 0.29-0.68 for those below the gate (it evaluates at c = 1).")
    assert gate_by_knees(experts[:2]) == " Passed of trained by knee count: 1: 1 of 1, 3: 1 of 1."  # nobody below: no spans


def test_the_report_tells_a_below_gate_expert_with_its_second_chance_to_come_from_a_final_one():
    from types import SimpleNamespace

    from genbot.study.campaign.report import markdown, summarize

    plan = CountPlan(**{**MINI, "train": [11, 179, 274], "test": [8], "counts": [1], "data_counts": [1], "seeds": 1,
                        "gate": 20.0, "expert_iterations": 1000, "expert_extend_to": 2500})

    def entry(ret: float, iterations: int):
        return SimpleNamespace(id="", data={"evaluation": {"mean_return": ret, "stderr": 0.5, "fall_fraction": 0.1},
                                            "iterations": iterations, "config": {}})

    experts = {"quadruped/0011": entry(25.0, 1000), "quadruped/0179": entry(14.0, 1000), "quadruped/0274": entry(18.0, 2500)}
    summary = summarize(plan, experts, ["quadruped/0011"], [], [], {}, None)
    assert summary["gate"]["to_come"] == 1
    text = markdown(summary)
    assert "1 at or above the gate of 20/60 (pass rate 0.33; 1 below it with its second chance to come)" in text
    assert "1 of 3 experts passed the gate of 20/60; 1 below it with its second chance to come;" in text
    assert "| no (below the gate; second chance to come) |" in text and text.count("| no (below the gate) |") == 1


def test_the_report_holds_each_of_the_plans_floors_against_its_figure():
    from types import SimpleNamespace

    from genbot.study.campaign.report import markdown, summarize

    plan = CountPlan(**{**MINI, "train": [11, 179], "test": [8], "counts": [1], "data_counts": [1], "seeds": 1, "gate": 20.0,
                        "targets": {"pass_rate": 0.5, "own_robot_ratio": 0.8}})
    experts = {r: SimpleNamespace(id="", data={"evaluation": {"mean_return": ret, "stderr": 0.5, "fall_fraction": 0.1}, "iterations": 1000,
                                               "config": {}}) for r, ret in (("quadruped/0011", 25.0), ("quadruped/0179", 14.0))}
    summary = summarize(plan, experts, ["quadruped/0011"], [], [], {}, None)  # no student yet: its figures are not measured
    assert [(r["target"], r["measured"], r["holds"]) for r in summary["targets"]] == [("pass_rate", 0.5, True), ("own_robot_ratio", None, False)]
    text = markdown(summary)
    assert "| experts at or above the gate, as a share of those trained | at least 0.5 | 0.50 | yes |" in text
    assert "| students on their own training robots, x their experts' return (mean over C2 students) | at least 0.8 | - | not yet measured |" in text
    assert summarize(replace(plan, targets={"pass_rate": 0.51}), experts, ["quadruped/0011"], [], [], {}, None)["targets"][0]["holds"] is False


def test_knee_counts_shown_in_training_are_compared_within_a_count():
    from types import SimpleNamespace

    one, three = "quadruped/0008", "quadruped/0274"  # test robots with 1 and 3 knees per leg
    students = [CurveStudent("C2", 1, 0, ("quadruped/0011",)), CurveStudent("C2", 1, 1, ("quadruped/0231",)),
                CurveStudent("C2", 2, 0, ("quadruped/0011", "quadruped/0231")), CurveStudent("C8", 2, 0, ("quadruped/0011", "quadruped/0231"), 0.5)]
    returns = {"n01-s0": (10.0, 1.0), "n01-s1": (2.0, 6.0), "n02-s0": (8.0, 5.0), "data-n02": (100.0, 100.0)}  # C8 is left out
    entries = {name: SimpleNamespace(data={"evaluation": {"test": {one: {"mean_return": a}, three: {"mean_return": b}}}})
               for name, (a, b) in returns.items()}
    rows = {r["knees"]: r for r in shown_knees(students, entries, [one, three])}
    assert rows[1] == {"knees": 1, "shown_pairs": 2, "shown": 9.0, "unshown_pairs": 1, "unshown": 2.0, "difference": 8.0, "counts_compared": 1}
    assert rows[3] == {"knees": 3, "shown_pairs": 2, "shown": 5.5, "unshown_pairs": 1, "unshown": 1.0, "difference": 5.0, "counts_compared": 1}
    assert set(rows) == {1, 3}


def test_a_student_with_little_data_trains_until_it_has_seen_the_floor_of_one_robots_data():
    """Two epochs at least, and at least five passes' worth of one robot's demonstrations: the 1- and
    2-robot C2 students and C8's students (one robot's data volume) train longer."""
    from genbot.study.campaign.design import distill_epochs

    plan, robots = COUNT_PLANS["cpu-quadruped"], tuple(f"quadruped/{i:04d}" for i in range(12))
    c2 = {n: distill_epochs(plan, CurveStudent("C2", n, 0, robots[:n])) for n in (1, 2, 3, 12)}
    assert c2 == {1: 5, 2: 3, 3: 2, 12: 2}
    assert {n: distill_epochs(plan, CurveStudent("C8", n, 0, robots[:n], 1 / n)) for n in (3, 6, 12)} == {3: 5, 6: 5, 12: 5}
    assert distill_config(plan, CurveStudent("C2", 1, 0, robots[:1])).epochs == 5
    assert distill_epochs(replace(plan, distill_min_robot_epochs=1), CurveStudent("C2", 1, 0, robots[:1])) == plan.distill_epochs
    assert distill_epochs(replace(plan, distill_min_robot_epochs=7), CurveStudent("C8", 1, 0, robots[:1], 0.7)) == 10  # 7 / 0.7 > 10 in floats


def test_a_stored_student_distilled_on_another_schedule_is_told_apart():
    from types import SimpleNamespace

    plan, student = COUNT_PLANS["cpu-quadruped"], CurveStudent("C2", 1, 0, ("quadruped/0011",))
    config = json.loads(json.dumps(asdict(distill_config(plan, student))))  # as an entry records it
    entry = SimpleNamespace(data={"config": config, "collect": {"steps": plan.collect_steps, "envs": plan.collect_envs}})
    assert schedule_mismatch(entry, plan, student) == []
    assert schedule_mismatch(entry, replace(plan, distill_min_robot_epochs=1), student) == ["epochs 5, the plan's 2"]
    assert schedule_mismatch(entry, replace(plan, collect_steps=300), student) == ["collect steps 600, the plan's 300"]
    assert schedule_mismatch(entry, replace(plan, seed=9), student) == [f"seed {plan.seed}, the plan's 9"]
    # a setting the entry predates counts at its default: no description noise
    older = SimpleNamespace(data={**entry.data, "config": {k: v for k, v in config.items() if k != "description_noise"}})
    assert schedule_mismatch(older, replace(plan, distill_description_noise=0.0), student) == []
    assert schedule_mismatch(older, plan, student) == [f"description_noise 0.0, the plan's {plan.distill_description_noise}"]
    # an entry from before the config was recorded: compared on its epochs, batch mode and widths, as noiseless
    legacy = SimpleNamespace(data={"distill": {"epochs": config["epochs"], "mode": "mixed"}, "model_config": config["model"]})
    assert schedule_mismatch(legacy, replace(plan, distill_description_noise=0.0), student) == []
    assert schedule_mismatch(legacy, plan, student) == [f"description_noise 0.0, the plan's {plan.distill_description_noise}"]
    assert schedule_mismatch(legacy, replace(plan, model="paper", distill_mode="per-robot", distill_description_noise=0.0), student) == [
        "mode mixed, the plan's per-robot", "another model"]


def test_second_chances_come_first_nearest_the_gate_then_first_passes(tmp_path):
    """The zoo holds /11 (5.0) and /179 (19.8) below the gate of 20 after 2 of 4 iterations, /25 done
    at 4 iterations (3.0, no chance left) and /88 above the gate; /127 and /195 are missing."""
    from genbot.study.campaign.experts import training_queue

    plan = CountPlan(**{**MINI, "train": [11, 179, 25, 88, 127, 195], "gate": 20, "expert_iterations": 2, "expert_extend_to": 4})
    for index, ret, iterations in ((11, 5.0, 2), (179, 19.8, 2), (25, 3.0, 4), (88, 25.0, 2)):
        folder = tmp_path / "expert" / "quadruped" / f"{index:04d}"
        folder.mkdir(parents=True)
        (folder / "entry.json").write_text(json.dumps({"kind": "expert", "files": {}, "iterations": iterations,
                                                       "evaluation": {"mean_return": ret}}))
    assert training_queue(plan, tmp_path) == ["quadruped/0179", "quadruped/0011", "quadruped/0127", "quadruped/0195"]


def test_only_seed_0_of_the_largest_counts_c2_students_keeps_its_onnx(tmp_path):
    """A count's students were the largest once and got ONNX; a larger count takes it from them (and
    from the C8 control and its other seeds) once its seed-0 student is in the zoo, not before, and
    every entry still verifies."""
    import torch

    from genbot.io import atomic_torch_save
    from genbot.policy.config import URMA_PRESETS
    from genbot.policy.urma import URMA
    from genbot.study.campaign.students import drop_stale_onnx
    from genbot.zoo import store

    model = URMA(URMA_PRESETS["tiny"])
    atomic_torch_save(tmp_path / "run/best.pt", {"model": model.state_dict(), "model_config": URMA_PRESETS["tiny"].to_dict(),
                                                  "robots": ["quadruped/11"], "epoch": 0, "val_loss": 1.0})
    students = [CurveStudent("C2", 1, 0, ("quadruped/0011",)), CurveStudent("C2", 2, 0, ("quadruped/0011", "quadruped/0179")),
                CurveStudent("C2", 2, 1, ("quadruped/0179", "quadruped/0011")), CurveStudent("C8", 2, 0, ("quadruped/0011", "quadruped/0179"), 0.5)]
    kept = {s.name: store.add_student(tmp_path / "run", f"mini/{s.name}", tmp_path / "zoo") for s in students}
    drop_stale_onnx(students, {k: e for k, e in kept.items() if k != "n02-s0"}, tmp_path / "zoo")
    onnx = {name: (tmp_path / "zoo/student/mini" / name / store.ONNX_FILE).is_file() for name in kept}
    assert onnx == {"n01-s0": True, "n02-s0": True, "n02-s1": False, "data-n02": False}  # n02-s0 to come: n01-s0 keeps it
    drop_stale_onnx(students, kept, tmp_path / "zoo")
    onnx = {name: (tmp_path / "zoo/student/mini" / name / store.ONNX_FILE).is_file() for name in kept}
    assert onnx == {"n01-s0": False, "n02-s0": True, "n02-s1": False, "data-n02": False}
    assert {name: store.ONNX_FILE in store.get(entry.id, tmp_path / "zoo").data["files"] for name, entry in kept.items()} == onnx
    assert [problem for _, problem in store.verify(tmp_path / "zoo")] == ["ok"] * 4


@pytest.mark.slow
def test_campaign_trains_into_the_zoo_and_rebuilds_the_report_from_it(tmp_path):
    (tmp_path / "plan.json").write_text(json.dumps({**MINI, "resources": {"distill": {"workers": 2}}}))
    assert isinstance(load_plan(str(tmp_path / "plan.json")), CountPlan)
    common = ("--zoo", "zoo", "--work", "work")
    r = genbot("study", "plan.json", *common, "--max-experts", "1", "--experts-only", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "zoo/expert/quadruped/0011/entry.json").is_file() and not (tmp_path / "zoo/expert/quadruped/0179").exists()
    assert "1 experts in the zoo" in r.stdout
    go2 = ROBOTS / "unitree_go2.urdf"
    transfer = ("--transfer", str(go2)) if go2.is_file() else ()  # a third-party robot file, in ../shared when present
    # a capped stop: seed 0 of the first count only, and a report of what the zoo holds
    r = genbot("study", "plan.json", *common, "--max-students", "1", "--out", "partial", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert [s["student"] for s in json.loads((tmp_path / "partial/results.json").read_text())["students"]] == ["student/mini/n01-s0"]
    assert "not in the zoo on the plan's schedule, left out of the report: n01-s1, n02-s0, data-n02" in r.stdout
    # a stage that fails still leaves the report of what the zoo holds, then says what failed
    bad = tmp_path / "work/demos/quadruped_0179.h5"
    bad.write_text("not HDF5")
    r = genbot("study", "plan.json", *common, "--out", "failed", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.startswith("genbot: error: 1 of 2 collections failed, first quadruped/0179"), r.stderr
    assert [s["student"] for s in json.loads((tmp_path / "failed/results.json").read_text())["students"]] == ["student/mini/n01-s0"]
    bad.unlink()
    r = genbot("study", "plan.json", *common, "--out", "report", *transfer, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "report/results.json").read_text())
    assert summary["gate"] == {"threshold": -100, "trained": 2, "passed": 2, "pass_rate": 1.0, "pool": 2, "to_come": 0}
    assert [p["count"] for p in summary["points"]] == [1, 2] and summary["points"][0]["seeds"] == 2
    assert set(summary["data_curve"]) == {"1", "2"} and summary["zero_action"] is not None
    students = {s["student"] for s in summary["students"]}
    assert students == {"student/mini/n01-s0", "student/mini/n01-s1", "student/mini/n02-s0", "student/mini/data-n02"}
    # students run two at a time: the capped stop's one in its own process, then the other three on a
    # pool of two, each as soon as a worker is free. The C8 student is queued last; it starts when the
    # 1-robot n01-s1 is done, before the 2-robot n02-s0 is (a batch of two waited for both).
    rows = {r["out"].split("/")[-1].rsplit("-", 1)[0]: r for line in (tmp_path / "work/tasks.jsonl").read_text().splitlines()
            if (r := json.loads(line))["stage"] == "student"}
    assert set(rows) == {"n01-s0", "n01-s1", "n02-s0", "data-n02"} and len({r["pid"] for r in rows.values()}) == 3
    assert rows["data-n02"]["started"] < rows["n02-s0"]["started"] + rows["n02-s0"]["seconds"]
    assert all(r["status"].endswith("evaluations run, the rest kept") for r in rows.values())
    from genbot.study.campaign.students import robots_of, stored_students  # what a later design keeps: every stored student's robots

    kept = robots_of(stored_students(load_plan(str(tmp_path / "plan.json")), tmp_path / "zoo"))
    assert kept == {"n01-s0": ("quadruped/0011",), "n01-s1": ("quadruped/0179",), "n02-s0": ("quadruped/0011", "quadruped/0179"),
                    "data-n02": ("quadruped/0011", "quadruped/0179")}
    largest = json.loads((tmp_path / "zoo/student/mini/n02-s0/entry.json").read_text())
    assert "urma.onnx" in largest["files"] and largest["robots"] == ["quadruped/0011", "quadruped/0179"]
    assert largest["config"]["epochs"] == 1 and largest["config"]["mode"] == "mixed" and largest["collect"] == {"steps": 40, "envs": 16}
    assert "urma.onnx" not in json.loads((tmp_path / "zoo/student/mini/n01-s0/entry.json").read_text())["files"]
    for name in ("points.csv", "scaling.png", "report.md"):
        assert (tmp_path / "report" / name).stat().st_size > 0
    report = (tmp_path / "report/report.md").read_text()
    assert "Verdict: inconclusive" in report
    assert "## Reading the result" in report and "Expert quality: 2 of 2 experts passed" in report and "1: 1 of 1, 2: 1 of 1." in report and "## Test robots by trait" in report
    assert "Data volume on the same robots: 2 robots with 0.5 of the data each (C8)" in report and "(student/mini/n02-s0)" in report
    # both test robots have one knee: shown to n01-s0 (quadruped/11) and n02-s0, never to n01-s1 (quadruped/179, two knees)
    (knee,) = summary["shown_knees"]
    assert (knee["knees"], knee["shown_pairs"], knee["unshown_pairs"], knee["counts_compared"]) == (1, 4, 2, 1)
    test = {s["student"]: s["test_mean"] for s in summary["students"]}
    assert knee["difference"] == pytest.approx(test["student/mini/n01-s0"] - test["student/mini/n01-s1"])
    assert "## Knee counts shown in training" in report and "(1 knee) against one whose count none has" in report
    # what it cost: every expert's training and every student's distillation, as their entries record it
    assert "the 2 experts trained for" in report and "4 of the 4 students distilled for" in report
    from genbot.host import native_bf16

    assert f"| 2 | {'bf16' if native_bf16('cpu') else 'float32'} |" in report  # each expert's iterations and precision
    assert all(s["distill_hours"] > 0 for s in summary["students"]) and all(e["train_hours"] > 0 for e in summary["experts"])
    assert all(s["epochs"] == 1 for s in summary["students"]) and "| data | epochs | test mean |" in report
    assert {g["trait"] for g in summary["by_trait"]} == {"knees", "knee limit"}
    clips = summary["clips"]
    assert [c["label"] for c in clips][:2] == ["best", "worst"] and all((tmp_path / "report" / c["file"]).is_file() for c in clips)
    if transfer:
        assert clips[-1]["label"].startswith("transfer") and clips[-1]["robot"] == "unitree_go2.urdf" and clips[-1]["file"].endswith(".gif")
    assert all(f"]({c['file']})" in report for c in clips)
    r = genbot("zoo", "verify", "--zoo", "zoo", cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.count(" ok") >= 6, r.stdout

    # A fresh clone with the zoo: no training, no evaluation, the same figures.
    r = genbot("study", "plan.json", "--zoo", "zoo", "--work", "fresh", "--out", "again", "--from-zoo", *transfer, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    again = json.loads((tmp_path / "again/results.json").read_text())
    assert not (tmp_path / "fresh").exists()
    assert again["points"] == summary["points"] and again["fit"] == summary["fit"] and again["zero_action"] == summary["zero_action"]

    # The main job on that zoo: a student from its experts, held-out evaluation, ONNX, latents, deployment loop.
    r = genbot("pipeline", "--zoo", "zoo", "--plan", "plan.json", "--out", "main", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "held-out quadrupeds it never saw" in r.stdout and "zero action" in r.stdout and "deployment loop" in r.stdout
    assert (tmp_path / "main/zoo/student/mini/n02-s0/urma.onnx").is_file() and any((tmp_path / "main/latents").glob("*.png"))
    assert not (tmp_path / "zoo/student/pipeline").exists()  # the repository's zoo is read, never written


def test_a_missing_expert_and_a_second_chance_train_side_by_side(tmp_path):
    """quadruped/11 is in the zoo below the gate after 2 of its 4 iterations (its state kept), and
    quadruped/179 is missing: one `run_experts` call (one at a time, as the plan's resources say)
    takes 11 on to 4 (a second chance comes before a first pass) and 179 to 2; 179, below the gate
    too, goes on to its own second chance in the same call, in place of its first entry, and gets
    no third."""
    from genbot.experts.fanout import run_experts
    from genbot.io import read_json, read_jsonl
    from genbot.resources import StageResources
    from genbot.study.campaign import run_campaign
    from genbot.zoo import store

    plan = CountPlan(**{**MINI, "gate": 1e9, "expert_extend_to": 4})
    elsewhere, zoo = tmp_path / "elsewhere", tmp_path / "zoo"
    run_experts(["quadruped/11"], elsewhere, plan.expert_preset, StageResources(), iterations=2, num_envs=plan.expert_envs,
                overrides={"seed": plan.expert_seed})
    store.add_expert(elsewhere / "quadruped" / "0011", zoo, envs=8, training_state=True)
    lines: list[str] = []
    run_campaign(plan, tmp_path / "out", zoo, tmp_path / "work", experts_only=True, log=lines.append)
    assert [line for line in lines if line.startswith("stage 1/4") or "second chance" in line] == [
        "stage 1/4: training 2 expert(s) (cpu, iterations: quadruped/0011 to 4, quadruped/0179 to 2)",
        "  quadruped/0179: below the gate; its second chance, to 4 iterations, is next",
    ]
    assert [store.get(store.expert_id(r), zoo).data["iterations"] for r in ("quadruped/11", "quadruped/179")] == [4, 4]
    assert read_json(tmp_path / "work" / "experts" / "quadruped" / "0179" / "metrics.json")["resumed_at"] == 2  # 2, then on to 4
    assert [r["status"] for r in read_jsonl(tmp_path / "work" / "tasks.jsonl")] == ["trained"] * 3
    run_campaign(plan, tmp_path / "out", zoo, tmp_path / "work", experts_only=True, log=lines.append)
    assert len(read_jsonl(tmp_path / "work" / "tasks.jsonl")) == 3  # no third chance


def test_a_below_gate_expert_continues_from_the_zoos_training_state_on_a_fresh_machine(tmp_path):
    """The first 2 iterations ran elsewhere: only the zoo (actor + training state) came along. The
    campaign rebuilds the run from the entry and continues it to 4, not from scratch; the state
    file is dropped once training is final, and a corrupted one is refused by its hash."""
    import torch

    from genbot.errors import GenbotError
    from genbot.experts.fanout import run_experts
    from genbot.io import read_json
    from genbot.resources import StageResources
    from genbot.study.campaign import run_campaign
    from genbot.zoo import store
    from genbot.zoo import training_state

    plan = CountPlan(**{**MINI, "train": [11], "test": [8], "counts": [1], "data_counts": [1], "seeds": 1, "gate": 1e9,
                        "expert_extend_to": 4})
    elsewhere = tmp_path / "elsewhere"
    run_experts(["quadruped/11"], elsewhere, plan.expert_preset, StageResources(), iterations=2, num_envs=plan.expert_envs,
                overrides={"seed": plan.expert_seed})
    run = elsewhere / "quadruped" / "0011"
    entry = store.add_expert(run, tmp_path / "zoo", envs=8, training_state=True)
    saved = torch.load(run / "latest.pt", weights_only=False)
    stored = training_state.load(entry.folder / store.STATE_FILE)
    assert stored["iter"] == saved["iter"] == 1 and set(stored["optimizer_state_dict"]["state"]) == set(saved["optimizer_state_dict"]["state"])
    for part in ("actor_state_dict", "critic_state_dict"):
        assert all(torch.equal(stored[part][k], saved[part][k]) for k in saved[part])

    run_campaign(plan, tmp_path / "out", tmp_path / "zoo", tmp_path / "work", experts_only=True, log=lambda m: None)
    metrics = read_json(tmp_path / "work" / "experts" / "quadruped" / "0011" / "metrics.json")
    assert metrics["resumed_at"] == 2 and metrics["iterations"] == 4 and metrics["restored_from"] == entry.id
    final = store.get(entry.id, tmp_path / "zoo")
    assert final.data["iterations"] == 4 and store.STATE_FILE not in final.data["files"]
    assert not (final.folder / store.STATE_FILE).exists() and final.data["train_seconds"] > entry.data["train_seconds"]

    again = store.add_expert(run, tmp_path / "zoo2", envs=8, training_state=True)
    state_file = again.folder / store.STATE_FILE
    state_file.write_bytes(state_file.read_bytes()[:-8] + b"\0" * 8)
    with pytest.raises(GenbotError, match="does not match its recorded sha256"):
        store.restore_run(again.id, tmp_path / "restored", tmp_path / "zoo2")
    lines = []  # as if it had passed and a kill came before its state was dropped: the next run drops it
    tidy_states(replace(plan, gate=0.0), tmp_path / "zoo2", lines.append)
    assert store.STATE_FILE not in store.get(again.id, tmp_path / "zoo2").data["files"] and not state_file.exists()
    assert lines == [f"  {again.id}: its training state dropped (no second chance to come)"]


def test_a_stopped_expert_run_goes_on_from_the_zoo_on_a_fresh_machine(tmp_path):
    """A session stopped an expert after 2 of its 4 iterations and kept it as an unfinished entry;
    only the zoo came along. The next study restores the run from that entry, trains the other 2,
    adds the expert and removes the unfinished entry. A finished run is refused as unfinished."""
    from genbot.errors import GenbotError
    from genbot.experts.config import expert_config
    from genbot.experts.train import train_expert
    from genbot.generate.importer import import_robot
    from genbot.io import read_json
    from genbot.study.campaign import run_campaign
    from genbot.zoo import store

    plan = CountPlan(**{**MINI, "train": [11], "test": [8], "counts": [1], "data_counts": [1], "seeds": 1, "expert_iterations": 4})
    run, zoo = tmp_path / "elsewhere", tmp_path / "zoo"

    def stop(row):
        if row["iteration"] == 2:  # the session ends: iterations 0-1 are checkpointed, 2 is lost
            raise RuntimeError("stopped")

    with pytest.raises(RuntimeError, match="stopped"):
        train_expert(import_robot("quadruped/11"), run, expert_config("cpu", num_envs=plan.expert_envs, seed=plan.expert_seed, save_interval=2),
                     iterations=4, robot_source="quadruped/0011", on_iteration=stop)
    kept = store.add_unfinished(run, zoo)
    assert kept.id == "unfinished/quadruped/0011" and kept.data["iterations"] == 2 and kept.data["target_iterations"] == 4
    assert dict(store.verify(zoo)) == {kept.id: "ok"}

    run_campaign(plan, tmp_path / "out", zoo, tmp_path / "work", experts_only=True, log=lambda m: None)
    done = tmp_path / "work" / "experts" / "quadruped" / "0011"
    metrics = read_json(done / "metrics.json")
    assert metrics["resumed_at"] == 2 and metrics["iterations"] == 4 and metrics["restored_from"] == kept.id
    assert store.get("expert/quadruped/0011", zoo).data["iterations"] == 4 and not (zoo / kept.id).exists()
    with pytest.raises(GenbotError, match="finished all 4 iterations"):
        store.add_unfinished(done, zoo)


def _stat(pid: int) -> list[str]:
    """A process's state and parent from /proc ([] once it is gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[:2]
    except OSError:
        return []


def _children(pid: int) -> list[int]:
    return [int(p.name) for p in Path("/proc").iterdir() if p.name.isdigit() and _stat(int(p.name))[1:] == [str(pid)]]


@pytest.mark.parametrize("workers,stop", [(1, "SIGTERM"), (2, "SIGTERM"), (2, "Ctrl-C"), (2, "SIGTERM to the group")])
def test_a_stopped_study_keeps_its_running_experts_in_the_zoo(tmp_path, workers, stop):
    """SIGTERM to `genbot study`, a terminal's Ctrl-C (SIGINT to its whole process group) or a
    batch system's stop (SIGTERM to the group) while its experts train (in this process, or two on a pool): each saves at its last finished
    iteration, the study keeps each as an unfinished zoo entry and names it, starts nothing more and
    exits 130, and no worker is left running."""
    import os
    import signal
    import time

    from genbot.io import read_jsonl
    from genbot.zoo import store

    (tmp_path / "plan.json").write_text(json.dumps({**MINI, "expert_iterations": 400, "expert_envs": 16}))
    proc = subprocess.Popen([sys.executable, "-m", "genbot.cli", "study", "plan.json", "--zoo", "zoo", "--work", "work",
                             "--experts-only", "--workers", str(workers)], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    runs = {i: tmp_path / "work" / "experts" / "quadruped" / f"{i:04d}" for i in (11, 179)[:workers]}
    end = time.time() + 240
    while not all(len(read_jsonl(r / "progress.jsonl")) >= 3 for r in runs.values() if (r / "progress.jsonl").is_file()) \
            or not all((r / "progress.jsonl").is_file() for r in runs.values()):
        assert proc.poll() is None and time.time() < end, proc.communicate()
        time.sleep(0.5)
    pool = _children(proc.pid)
    if stop == "SIGTERM":
        proc.send_signal(signal.SIGTERM)
    else:
        os.killpg(proc.pid, signal.SIGINT if stop == "Ctrl-C" else signal.SIGTERM)
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 130 and "interrupted" in err, (out, err)
    for i, run in runs.items():
        entry = store.get(f"unfinished/quadruped/{i:04d}", tmp_path / "zoo").data
        assert 3 <= entry["iterations"] < 400 and entry["target_iterations"] == 400
        assert f"unfinished/quadruped/{i:04d}: kept at {entry['iterations']} of 400 iterations" in out
    assert not (tmp_path / "zoo" / "expert").exists()  # nothing ran to the end, nothing else started
    assert dict(store.verify(tmp_path / "zoo")) == {f"unfinished/quadruped/{i:04d}": "ok" for i in runs}
    time.sleep(1)
    assert [p for p in pool if _stat(p)[:1] not in ([], ["Z"])] == []  # gone (or a zombie awaiting its reaper)


def test_a_stopped_second_chance_goes_on_from_where_it_stopped(tmp_path):
    """Elsewhere, an expert below the gate after its budget of 2 was kept with its state, and its
    extension to 6 stopped after 4 and was kept as unfinished. A fresh machine continues from 4,
    the furthest state the zoo holds, not from 2."""
    from genbot.experts.config import expert_config
    from genbot.experts.fanout import run_experts
    from genbot.experts.train import train_expert
    from genbot.generate.importer import import_robot
    from genbot.io import read_json
    from genbot.resources import StageResources
    from genbot.study.campaign.experts import furthest_state
    from genbot.study.campaign import run_campaign
    from genbot.zoo import store

    plan = CountPlan(**{**MINI, "train": [11], "test": [8], "counts": [1], "data_counts": [1], "seeds": 1, "gate": 1e9,
                        "expert_extend_to": 6})
    elsewhere, zoo = tmp_path / "elsewhere", tmp_path / "zoo"
    run_experts(["quadruped/11"], elsewhere, plan.expert_preset, StageResources(), iterations=2, num_envs=plan.expert_envs,
                overrides={"seed": plan.expert_seed})
    run = elsewhere / "quadruped" / "0011"
    store.add_expert(run, zoo, envs=8, training_state=True)

    def stop(row):
        if row["iteration"] == 4:
            raise RuntimeError("stopped")

    with pytest.raises(RuntimeError, match="stopped"):
        train_expert(import_robot("quadruped/11"), run, expert_config("cpu", num_envs=plan.expert_envs, seed=plan.expert_seed, save_interval=2),
                     iterations=6, resume=True, robot_source="quadruped/0011", on_iteration=stop)
    import shutil

    other = tmp_path / "other_seed"  # a run of another seed is no second chance of this expert: its state stays
    shutil.copytree(run, other)
    config = json.loads((other / "config.json").read_text())
    config["expert"]["seed"] += 1
    (other / "config.json").write_text(json.dumps(config))
    assert "superseded" not in store.add_unfinished(other, zoo).data
    assert store.STATE_FILE in store.get("expert/quadruped/0011", zoo).data["files"]
    assert furthest_state(plan, zoo, "quadruped/0011") == "expert/quadruped/0011"  # not another seed's run, though further
    unfinished = store.add_unfinished(run, zoo)
    assert unfinished.data["iterations"] == 4 and unfinished.data["superseded"] == "expert/quadruped/0011/state.safetensors"
    expert = store.get("expert/quadruped/0011", zoo)  # its own state at 2 is superseded: one 5 MB state per robot
    assert store.STATE_FILE not in expert.data["files"] and not (expert.folder / store.STATE_FILE).exists()
    entry_file = unfinished.folder / store.ENTRY  # as if another machine's run had gone on to 5: this one's 4 is refused
    data = json.loads(entry_file.read_text())
    entry_file.write_text(json.dumps({**data, "iterations": 5}))
    with pytest.raises(GenbotError, match="further along"):
        store.add_unfinished(run, zoo)
    entry_file.write_text(json.dumps(data))
    shutil.copytree(unfinished.folder, tmp_path / "unfinished_copy")

    run_campaign(plan, tmp_path / "out", zoo, tmp_path / "work", experts_only=True, log=lambda m: None)
    metrics = read_json(tmp_path / "work" / "experts" / "quadruped" / "0011" / "metrics.json")
    assert metrics["resumed_at"] == 4 and metrics["iterations"] == 6 and metrics["restored_from"] == "unfinished/quadruped/0011"
    assert store.get("expert/quadruped/0011", zoo).data["iterations"] == 6 and not (zoo / "unfinished").joinpath("quadruped", "0011").exists()
    shutil.copytree(tmp_path / "unfinished_copy", unfinished.folder)  # what a kill before its removal leaves
    lines = []
    tidy_states(plan, zoo, lines.append)
    assert not unfinished.folder.exists() and lines == ["  unfinished/quadruped/0011: removed (its expert needs no more training from it)"]


def test_the_report_says_when_students_trained_for_different_epochs():
    from genbot.study.campaign.report import diagnosis

    def student(curve, count, epochs):
        return {"curve": curve, "count": count, "epochs": epochs, "robots": [f"quadruped/{i:04d}" for i in range(count)],
                "data_fraction": 1.0 if curve == "C2" else 1 / count, "test_mean": 1.0, "student": f"{curve}-{count}"}

    summary = {"gate": {"trained": 0}, "points": [], "per_robot": [], "students": [student("C2", 1, 5), student("C2", 1, 5)]}
    assert not any(line.startswith("Distillation epochs") for line in diagnosis(summary))  # one schedule: nothing to say
    summary["students"] += [student("C2", 3, 2), student("C8", 3, 5), student("C2", 2, None)]  # None: an entry without the record
    (line,) = [line for line in diagnosis(summary) if line.startswith("Distillation epochs")]
    assert line.endswith("C2 at 1 robot: 5; C2 at 2 robots: -; C2 at 3 robots: 2; C8 at 3 robots: 5.")
    (volume,) = [line for line in diagnosis(summary) if line.startswith("Data volume")]  # C8 against its C2 twin: both epochs shown
    assert "(C8, 5 epochs) 1.00 against 1.00 with all of it (C2-3, 2 epochs)" in volume
