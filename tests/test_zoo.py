"""The zoo on real files: a trained expert and a URMA stored, verified, loaded by id, corruption refused."""

import json
import os
import shutil
import subprocess
import sys

import pytest
import torch

from genbot.envs import EnvConfig, LocomotionEnv
from genbot.errors import GenbotError
from genbot.experts.config import expert_config
from genbot.experts.policy import ExpertPolicy
from genbot.experts.train import train_expert
from genbot.generate.importer import import_robot
from genbot.io import atomic_torch_save
from genbot.policy.urma import URMA
from genbot.policy.config import URMAConfig
from genbot.zoo import add_expert, add_student, entries, get, load_policy, resolve, verify

TINY = dict(num_envs=16, num_steps_per_env=8, hidden_dims=(32, 32), save_interval=2)
SMALL_URMA = URMAConfig(mask_dim=16, general_latent_dim=16, core_dims=(32, 32), action_description_dim=16, decoder_dim=16)


def genbot(*args, cwd=None, zoo=None):
    env = {**os.environ, **({"GENBOT_ZOO": str(zoo)} if zoo else {})}
    return subprocess.run([sys.executable, "-m", "genbot.cli", *args], capture_output=True, text=True, cwd=cwd, env=env)


def one_error_line(r, needle):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and lines[0].startswith("genbot: error:") and needle in lines[0], lines


@pytest.fixture(scope="module")
def zoo(tmp_path_factory):
    """A zoo with one 3-iteration expert of quadruped/8 and one small URMA trained on nothing."""
    root = tmp_path_factory.mktemp("zoo")
    run = tmp_path_factory.mktemp("expert")
    train_expert(import_robot("quadruped/8"), run, expert_config("cpu", **TINY), iterations=3, robot_source="quadruped/8")
    expert = add_expert(run, root, dtype="float32", envs=8)
    student_run = tmp_path_factory.mktemp("student")
    torch.manual_seed(0)
    model = URMA(SMALL_URMA)
    atomic_torch_save(student_run / "best.pt", {"model": model.state_dict(), "model_config": SMALL_URMA.to_dict(),
                                                "robots": ["quadruped/8"], "epoch": 0, "val_loss": 1.0})
    student = add_student(student_run, "quadruped-1", root)
    return root, run, expert, student


def test_an_expert_entry_records_its_run_and_acts_as_its_checkpoint(zoo):
    root, run, expert, _ = zoo
    assert [e.id for e in entries(root)] == ["expert/quadruped/0008", "student/quadruped-1"]
    data = get("zoo:expert/quadruped/0008", root).data
    assert data["robot"] == "quadruped/0008" and data["preset"] == "cpu" and data["iterations"] == 3
    assert data["env_steps"] == 3 * 16 * 8 and data["seed"] == 42 and data["machine"] and data["commit"]
    protocol = data["evaluation"]["protocol"]
    assert protocol == {"curriculum": 1.0, "max_steps": 1000, "envs": 8, "seed": 1, "return": "until the first fall"}
    assert data["config"]["expert"]["hidden_dims"] == [32, 32]
    assert set(data["files"]) == {"actor.safetensors"} and len(data["files"]["actor.safetensors"]["sha256"]) == 64
    assert verify(root) == [("expert/quadruped/0008", "ok"), ("student/quadruped-1", "ok")]
    shutil.copytree(root / "student" / "quadruped-1", root / "student" / ".quadruped-1.old")  # what a killed swap leaves
    assert [e.id for e in entries(root)] == ["expert/quadruped/0008", "student/quadruped-1"]
    shutil.rmtree(root / "student" / ".quadruped-1.old")
    env = LocomotionEnv(import_robot("quadruped/8"), EnvConfig(num_envs=4))
    stored, trained = load_policy("zoo:expert/quadruped/0008", root=root), ExpertPolicy(run)
    assert torch.equal(stored.act(env), trained.act(env))  # float32 storage is exact
    with pytest.raises(GenbotError, match="exists already"):
        add_expert(run, root, envs=8)


def test_float16_storage_rounds_but_keeps_the_policy(zoo, tmp_path):
    _, run, _, _ = zoo
    entry = add_expert(run, tmp_path, dtype="float16", envs=8)
    assert entry.data["dtype"] == "float16" and entry.weights.stat().st_size < 0.6 * zoo[2].weights.stat().st_size
    env = LocomotionEnv(import_robot("quadruped/8"), EnvConfig(num_envs=4))
    half, full = ExpertPolicy(entry.weights).act(env), ExpertPolicy(run).act(env)
    assert torch.allclose(half, full, atol=2e-3) and not torch.equal(half, full)


def test_a_corrupted_or_foreign_file_is_refused_with_one_line(zoo, tmp_path):
    root = tmp_path / "zoo"
    shutil.copytree(zoo[0], root)
    weights = root / "expert" / "quadruped" / "0008" / "actor.safetensors"
    blob = bytearray(weights.read_bytes())
    blob[-3] ^= 0xFF
    weights.write_bytes(bytes(blob))
    with pytest.raises(GenbotError, match="does not match its recorded sha256"):
        resolve("zoo:expert/quadruped/0008", root)
    assert verify(root)[0][1].endswith("(corrupted or replaced)")
    one_error_line(genbot("evaluate", "zoo:expert/quadruped/0008", "quadruped/8", zoo=root), "sha256")
    one_error_line(genbot("zoo", "verify", "--zoo", str(root)), "1 of 2 entries failed")
    one_error_line(genbot("evaluate", "zoo:expert/quadruped/9999", "quadruped/8", zoo=root), "no such entry")
    (tmp_path / "foreign.safetensors").write_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00{}      ")
    one_error_line(genbot("evaluate", str(tmp_path / "foreign.safetensors"), "quadruped/8"), "not a GenBot policy file")
    (tmp_path / "truncated.safetensors").write_bytes(zoo[2].weights.read_bytes()[:1000])
    one_error_line(genbot("evaluate", str(tmp_path / "truncated.safetensors"), "quadruped/8"), "not a readable safetensors file")


def test_zoo_ids_work_in_evaluate_export_and_transfer(zoo, tmp_path):
    root = zoo[0]
    r = genbot("zoo", "list", "--json", zoo=root)
    assert r.returncode == 0, r.stderr
    assert [e["id"] for e in json.loads(r.stdout)] == ["expert/quadruped/0008", "student/quadruped-1"]
    r = genbot("evaluate", "zoo:expert/quadruped/0008", "quadruped/8", "--envs", "4", "--json", str(tmp_path / "e.json"), zoo=root)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "e.json").read_text())["results"][0]["robot"] == "quadruped/8"
    r = genbot("export", "zoo:student/quadruped-1", "--onnx", str(tmp_path / "s.onnx"), zoo=root)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "s.onnx").stat().st_size > 1000
    r = genbot("transfer", "zoo:student/quadruped-1", "--robot", "quadruped/8", "--envs", "4", zoo=root)
    assert r.returncode == 0, r.stderr
    assert "unrestricted" in r.stdout


def test_a_crafted_pickle_never_runs(tmp_path):
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    torch.save({"infos": {"train_cfg": {}}, "actor_state_dict": Payload()}, tmp_path / "evil.pt")
    assert not marker.exists()
    one_error_line(genbot("evaluate", str(tmp_path / "evil.pt"), "quadruped/8"), "evil.pt")
    one_error_line(genbot("export", str(tmp_path / "evil.pt"), "--onnx", str(tmp_path / "x.onnx")), "evil.pt")
    assert not marker.exists() and not (tmp_path / "x.onnx").exists()
