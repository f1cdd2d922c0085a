"""The fuzz suite (issue 30): every bad input through the CLI's own entry point ends in exactly one
`genbot: error:` line, exit code 2, no traceback, no new files, and no code run from a checkpoint.

In-process (`genbot.cli.main`, as the `genbot` script calls it) so that 60 cases cost one import;
tests/test_cli.py runs a few of them as subprocesses. Bad plans, whose checks all run before any
stage, are here too."""

import json
import os

import pytest

from broken_inputs import PWNED, make
from genbot.cli import main

CASES = [
    # numbers: positive counts, 0 means 0 where 0 is allowed, finite and in range
    (("evaluate", "afile", "quadruped/8", "--envs", "0"), "--envs: 0: expected a positive integer"),
    (("evaluate", "afile", "quadruped/8", "--envs", "-4"), "--envs"),
    (("evaluate", "afile", "quadruped/8", "--envs", "abc"), "'abc'"),
    (("evaluate", "afile", "quadruped/8", "--seed", "-1"), "--seed"),
    (("collect", "afile", "--steps", "0"), "--steps"),
    (("collect", "afile", "--steps", "-5"), "--steps"),
    (("train-expert", "quadruped/8", "--save-interval", "0"), "--save-interval"),
    (("train-expert", "quadruped/8", "--threads", "-1"), "--threads"),
    (("train-expert", "quadruped/8", "--iterations", "x"), "--iterations"),
    (("train-expert", "quadruped/8", "--max-torque", "0"), "--max-torque"),
    (("distill", "--data", "adir", "--epochs", "0"), "--epochs"),
    (("distill", "--data", "adir", "--batch-size", "0"), "--batch-size"),
    (("distill", "--data", "adir", "--lr", "0"), "--lr"),
    (("distill", "--data", "adir", "--lr", "nan"), "--lr"),
    (("distill", "--data", "adir", "--weight-decay", "-1"), "--weight-decay"),
    (("distill", "--data", "adir", "--repeat", "0"), "--repeat"),
    (("distill", "--data", "adir", "--description-noise", "1.5"), "--description-noise"),
    (("distill", "--data", "adir", "--threads", "0"), "--threads: '0': expected auto or a positive integer"),
    (("distill", "--data", "adir", "--threads", "many"), "--threads: 'many': expected auto or a positive integer"),
    (("generate", "newdir", "--jobs", "0"), "--jobs"),
    (("experts", "--robots", "quadruped:train", "--workers", "0"), "--workers"),
    (("experts", "--robots", "quadruped:train", "--retries", "-1"), "--retries"),
    (("experts", "--robots", "quadruped:train", "--gpus-per-task", "-0.5"), "--gpus-per-task"),
    (("study", "tiny", "--workers", "0"), "--workers"),
    (("study", "cpu-quadruped", "--max-experts", "-1"), "--max-experts"),
    (("study", "cpu-quadruped", "--max-students", "x"), "--max-students"),
    # resources (issue 27): a device, an executor or a GPU request this machine cannot serve, before any work
    (("evaluate", "afile", "quadruped/8", "--backend", "warp", "--device", "cuda:0"), "no CUDA device"),
    (("evaluate", "afile", "quadruped/8", "--executor", "ray", "--device", "cuda:1"), "use cuda"),
    (("evaluate", "afile", "quadruped/8", "--executor", "ray", "--backend", "warp"), "--gpus-per-task > 0"),
    (("collect", "afile", "--backend", "cpu", "--device", "cuda:0"), "cpu backend"),
    (("distill", "--data", "adir", "--device", "tpu"), "expected cpu or cuda"),
    (("distill", "--data", "adir", "--executor", "ray", "--gpus-per-task", "1"), "this machine has 0 CUDA device(s)"),
    (("experts", "--robots", "quadruped/8", "--device", "cuda:0"), "cpu backend"),
    (("study", "tiny", "--device", "cuda:0"), "resources.experts: --device cuda:0"),
    (("study", "paper"), "resources.experts: --gpus-per-task 0.25: this machine has 0 CUDA device(s)"),
    (("pipeline", "--executor", "slurm"), "invalid choice"),
    (("distill-online", "afile", "--rounds", "0"), "--rounds"),
    (("distill-online", "afile", "--passes", "-1"), "--passes"),
    (("distill-online", "afile", "--eval-every", "-1"), "--eval-every"),
    (("distill-online", "zoo:expert/quadruped/0011", "--init", "afile"), "afile"),
    (("distill-online", "zoo:expert/quadruped/0011", "--init", "zoo:student/cpu-quadruped/n01-s0", "--model", "paper"), "another size"),
    (("transfer", "afile", "--robot", "quadruped/8", "--max-speed", "0"), "--max-speed"),
    (("deploy-sim", "x.onnx", "quadruped/8", "--seconds", "0"), "--seconds"),
    (("deploy-sim", "x.onnx", "quadruped/8", "--vx", "inf"), "--vx"),
    (("play", "afile", "quadruped/8", "--video", "v.mp4", "--curriculum", "2"), "--curriculum"),
    (("play", "afile", "quadruped/8", "--video", "v.mp4", "--steps", "0"), "--steps"),
    (("view", "quadruped/8", "--port", "70000"), "--port: 70000: expected an integer in [0, 65535]"),
    (("view", "quadruped/8", "--host", "no-such-host.invalid"), "--host no-such-host.invalid: cannot serve on it"),
    (("latents", "afile", "--robots", "quadruped/8", "--out", "lat", "--methods", "tsne,bogus"), "--methods tsne,bogus"),
    (("distill", "--data", "adir", "--device", "cudafoo"), "--device cudafoo: expected cpu or cuda[:N]"),
    (("evaluate", "afile", "quadruped/8", "--backend", "warp", "--device", "cuda:x"), "--device cuda:x: expected cpu or cuda[:N]"),
    (("study", "tiny", "--estimate", "--gpu-check", "gpu_list.json"), "its stages are a list"),
    (("study", "tiny", "--estimate", "--gpu-check", "gpu_rate.json"), "stage expert's env_steps_per_second is 'fast'"),
    # the command line itself
    ((), "required: command"),
    (("bogus",), "invalid choice"),
    (("evaluate",), "required: policy, robots"),
    (("train-expert", "quadruped/8", "--backend", "gpu"), "invalid choice"),
    (("distill", "--data", "adir", "--mode", "random"), "invalid choice"),
    (("study", "tiny", "--from-zoo"), "for count plans"),
    (("study", "tiny", "--max-students", "1"), "for count plans"),
    # robot files and ids
    (("describe", "binary.urdf"), "well-formed"),
    (("describe", "nan_limits.urdf"), "finite"),
    (("describe", "inverted.urdf"), "lower"),
    (("describe", "zero_effort.urdf"), "positive"),
    (("describe", ""), "empty"),
    (("describe", "adir"), "is a folder"),
    (("describe", "quadruped/8", "--nominal", "bogus"), "--nominal"),
    (("describe", "quadruped/8", "--class", "dogs"), "--class"),
    (("generate", "newdir", "--ids", "quadruped/999"), "quadruped/999"),
    (("split", "quadruped:train@2"), "2"),
    (("transfer", "afile", "--robot", "missing.urdf"), "afile"),
    # checkpoints: refused, never executed
    (("evaluate", "pickle.pt", "quadruped/8"), "refused"),
    (("evaluate", "truncated.pt", "quadruped/8"), "truncated.pt"),
    (("evaluate", "binary.pt", "quadruped/8"), "binary.pt"),
    (("evaluate", "whole.pt", "quadruped/8"), "whole.pt"),
    (("export", "pickle.pt", "--onnx", "out.onnx"), "refused"),
    (("collect", "truncated.pt", "--robot", "quadruped/8", "--out", "x.h5"), "truncated.pt"),
    (("latents", "binary.pt", "--robots", "quadruped/8", "--out", "lat"), "binary.pt"),
    (("deploy-sim", "missing.onnx", "quadruped/8"), "not found"),
    (("deploy-sim", "truncated.onnx", "quadruped/8"), "not a readable ONNX model"),
    (("deploy-sim", "adir", "quadruped/8"), "is a folder"),
    # data files
    (("validate-data", "foreign.h5"), "foreign.h5"),
    (("validate-data", "truncated.h5"), "truncated.h5"),
    (("validate-data", "binary.h5"), "binary.h5"),
    (("distill", "--data", "adir"), "no .h5"),
    (("distill", "--data", "h5dir", "--out", "student"), "foreign.h5"),
    (("stats", "afile"), "is a file"),
    (("study", "plan_list.json"), "JSON object"),
    # output paths, checked before any work
    (("train-expert", "quadruped/8", "--out", "afile"), "exists and is not a folder"),
    (("train-expert", "quadruped/8", "--out", "afile/sub"), "afile is not a folder"),
    (("collect", "afile", "--out", "adir"), "is a folder"),
    (("distill", "--data", "h5dir", "--out", "afile"), "--out afile"),
    (("latents", "afile", "--out", "afile"), "--out afile"),
    (("study", "cpu-quadruped", "--work", "afile"), "--work afile"),
    (("zoo", "verify", "--zoo", "afile"), "afile"),
    (("zoo", "add-unfinished", "adir"), "adir: holds no checkpoint"),
    (("evaluate", "zoo:../../etc", "quadruped/8"), "no such entry"),
    (("evaluate", "zoo:expert/quadruped/9999", "quadruped/8"), "no such entry"),
    (("zoo", "show", "student/nothing", "--zoo", "adir"), "no such entry"),
    (("evaluate", "afile", "quadruped/8"), "policy afile"),
    (("evaluate", "afile", "quadruped/8", "--json", "adir"), "--json adir: is a folder"),
    (("export", "afile", "--onnx", "nodir/x.onnx"), "folder nodir does not exist"),
    (("play", "afile", "quadruped/8", "--video", "missing/dir/x.mp4"), "does not exist"),
    (("stats", "adir", "--png", "afile/x.png"), "afile is not a folder"),
    (("stats", "missing"), "not found"),
    (("validate-data", "missing.h5"), "not found"),
    (("transfer", "missing.pt", "--robot", "quadruped/8"), "policy missing.pt"),
    (("distill", "--data", "afile"), "--data afile"),
    (("train-expert", "quadruped/8", "--preset", "huge"), "--preset huge"),
    (("train-expert", "quadruped/8", "--preset", "gpu"), "no CUDA device"),
    (("train-expert", "quadruped/8", "--iterations", "-3"), "--iterations: -3"),
    (("describe", "quadruped/999"), "quadruped indices"),
    (("describe", "nowhere/robot.urdf"), "no such file"),
    (("describe", "bad.urdf"), "well-formed"),
    (("generate", "afile"), "not a folder"),
    (("generate", "newdir", "--classes", "dogs"), "--classes"),
    (("split", "all:bogus"), "robot selection"),
    (("study", "nosuchplan"), "plan nosuchplan"),
]


def test_the_table_holds_at_least_sixty_inputs():
    assert len(CASES) >= 60


@pytest.mark.parametrize("args,needle", CASES, ids=[" ".join(a) or "(none)" for a, _ in CASES])
def test_bad_input(tmp_path, monkeypatch, capsys, args, needle):
    pwned = make(tmp_path)
    monkeypatch.chdir(tmp_path)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    try:
        code = main(list(args))
    except SystemExit as e:  # argparse's own errors
        code = e.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("genbot: error:") and needle in lines[0], lines
    assert not pwned.exists(), f"{PWNED}: a checkpoint ran code"
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    assert os.getcwd() == str(tmp_path)


STUDY_PLANS = [
    ('{"fractions": [-0.5]}', "fractions"), ('{"fractions": [0]}', "fractions"), ('{"fractions": [2.0]}', "fractions"),
    ('{"fractions": 0.5}', "expected a list"), ('{"curves": ["C99"]}', "curves"), ('{"seed": "x"}', "seed"),
    ('{"test_robots": {"quadruped": [999]}}', "0..331"), ('{"expert_preset": "huge"}', "expert_preset"),
    ('{"expert_preset": "gpu"}', "no CUDA device"),
    ('{"collect_envs": 0}', "collect_envs"), ('[1, 2]', "JSON object"), ('{"bogus": 1}', "unknown field"),
    ('{"resources": []}', "resources: expected an object"), ('{"resources": {"gpus": {}}}', "resources.gpus: no such field"),
    ('{"resources": {"experts": {"gpu": 1}}}', "resources.experts.gpu: no such field"),
    ('{"resources": {"experts": {"workers": "two"}}}', "resources.experts.workers: expected an integer"),
    ('{"resources": {"experts": {"workers": 0}}}', "workers >= 1"),
    ('{"resources": {"distill": {"device": "cuda:0"}}}', "resources.distill: --device cuda:0: no CUDA device"),
    ('{"resources": {"experts": {"executor": "slurm"}}}', "--executor slurm"),
    ('{"resources": {"experts": {"executor": "ray", "device": "cuda"}}}', "--gpus-per-task > 0"),
]
MINI_COUNT_PLAN = {
    "name": "mini", "train": [11, 179], "test": [8, 71], "counts": [1, 2], "seeds": 2, "data_counts": [2], "gate": -100,
}
COUNT_PLANS = [
    ({"train": [8]}, "train split"), ({"test": [11]}, "test split"), ({"counts": [0]}, "counts"), ({"counts": [99]}, "counts"),
    ({"resources": {"collect": {"backend": "gpu"}}}, "--backend gpu"), ({"expert_extend_to": 2}, "expert_extend_to"), ({"model": "huge"}, "model"), ({"gate": "high"}, "gate"), ({"seeds": 0}, "seeds"), ({"train": [11, 11]}, "distinct"),
    ({"distill_min_robot_epochs": 0}, "distill_min_robot_epochs"), ({"targets": {"speed": 1.0}}, "targets"),
    ({"targets": {"pass_rate": "most"}}, "targets"), ({"targets": {"pass_rate": float("inf")}}, "targets"),
    ({"distill_description_noise": "some"}, "distill_description_noise"), ({"distill_description_noise": 1.5}, "distill_description_noise"),
]


@pytest.mark.parametrize("plan,needle", STUDY_PLANS + [(json.dumps({**MINI_COUNT_PLAN, **o}), n) for o, n in COUNT_PLANS])
def test_a_bad_plan_fails_before_any_stage(tmp_path, monkeypatch, capsys, plan, needle):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plan.json").write_text(plan)
    code = main(["study", "plan.json", "--out", "study", "--zoo", "zoo", "--work", "work"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("genbot: error: plan") and needle in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]
