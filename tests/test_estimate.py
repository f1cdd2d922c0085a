"""`genbot study PLAN --estimate` (issue 27): the work counted from the plan, the paper's anchors
reproducing the paper's own budget, measured rates from a GPU check, bad requests as one line."""

import json

import pytest

from genbot.cli import main
from genbot.study.estimate import estimate, measured_rates, paper_rates, stage_work
from genbot.study.plan import PLANS


def test_the_paper_plan_on_the_papers_anchors_costs_what_the_paper_reports():
    result = estimate(PLANS["paper"], paper_rates(), gpus=160)
    w = result["work"]
    assert w["experts"] == 265 + 265 + 278  # every training robot (Table 8's complement)
    assert w["expert_steps"] == (530 * 17500 + 278 * 42500) * 4096 * 24
    assert w["demo_steps"] == 808 * 600 * 4096  # App. D: about 2e9 samples
    # Sec. 4.1: experts 5 days on 160 GPUs; the full-pool student one week on one H100.
    assert result["wall_hours"]["experts"] == pytest.approx(5 * 24, rel=0.05)
    assert result["longest_student_hours"] == pytest.approx(7 * 24, rel=0.05)


def test_measured_rates_replace_the_anchors_stage_by_stage(tmp_path):
    check = tmp_path / "gpu_check.json"
    check.write_text(json.dumps({"device_name": "H100", "stages": {
        "distill": [{"batch": "one robot", "precision": "bf16", "samples_per_second": 1e6},
                    {"batch": "mixed (4 robots)", "precision": "bf16", "samples_per_second": 9e6}],
        "env": [{"robot": "quadruped/0008", "envs": 4096, "env_steps_per_second": 4e5},
                {"robot": "quadruped/0008", "envs": 8192, "env_steps_per_second": 9e5}],
        "expert": "mujoco_warp not installed"}}))
    rates = measured_rates(check)
    assert (rates.distill_samples_per_s, rates.rollout_steps_per_s) == (1e6, 4e5)
    assert rates.expert_steps_per_s == paper_rates().expert_steps_per_s and "measured: env, distill" in rates.source
    tiny = estimate(PLANS["tiny"], rates, gpus=2)
    assert tiny["gpu_hours"]["distillation"] == pytest.approx(stage_work(PLANS["tiny"])["distill_samples"] / 1e6 / 3600)


@pytest.mark.parametrize("args,needle", [
    (("study", "cpu-quadruped", "--estimate"), "count plan"),
    (("study", "paper", "--estimate", "--gpu-check", "afile"), "--gpu-check afile"),
    (("study", "paper", "--estimate", "--gpus", "0"), "--gpus"),
])
def test_bad_estimate_requests_are_one_line(tmp_path, monkeypatch, capsys, args, needle):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    try:
        code = main(list(args))
    except SystemExit as e:
        code = e.code
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and needle in lines[0], lines


def test_the_estimate_prints_a_table_and_writes_json(tmp_path, capsys):
    assert main(["study", "paper", "--estimate", "--gpus", "8", "--json", str(tmp_path / "cost.json")]) == 0
    out = capsys.readouterr().out
    assert "GPU-hours" in out and "the paper's anchors" in out
    saved = json.loads((tmp_path / "cost.json").read_text())
    assert saved["gpus"] == 8 and saved["total_gpu_hours"] > 0
