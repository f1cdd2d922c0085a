"""Experts on a real generated robot: PPO iterations, resume, evaluation, demonstrations, fan-out."""

import json
import os
import shutil

import h5py
import numpy as np
import pytest
import torch

from genbot.data.demos import collect, read, validate
from genbot.data.config import CollectConfig
from genbot.errors import GenbotError
from genbot.experts.config import expert_config
from genbot.experts.evaluate import evaluate
from genbot.experts.fanout import run_experts
from genbot.resources import StageResources
from genbot.experts.policy import ExpertPolicy, NominalPosePolicy
from genbot.experts.train import load_checkpoint, make_runner, train_expert
from genbot.generate.importer import import_robot

TINY = dict(num_envs=16, num_steps_per_env=8, hidden_dims=(32, 32), save_interval=2)


@pytest.fixture(scope="module")
def robot():
    return import_robot("quadruped/8")


@pytest.fixture(scope="module")
def run(robot, tmp_path_factory):
    out = tmp_path_factory.mktemp("expert")
    train_expert(robot, out, expert_config("cpu", **TINY), iterations=3, robot_source="quadruped/8")
    return out


def test_training_changes_the_policy_and_checkpoints(robot, run):
    from genbot.envs import EnvConfig, LocomotionEnv

    assert (run / "latest.pt").is_file() and (run / "checkpoints" / "model_2.pt").is_file()
    assert (run / "metrics.json").is_file() and list((run / "tb").iterdir())
    cfg = expert_config("cpu", **TINY)
    torch.manual_seed(cfg.seed)
    fresh = make_runner(LocomotionEnv(robot, EnvConfig(num_envs=16)), cfg, "cpu").alg.save()["actor_state_dict"]
    trained = load_checkpoint(run / "latest.pt")["actor_state_dict"]
    assert any(not torch.equal(fresh[k], trained[k]) for k in fresh)
    rows = [json.loads(line) for line in (run / "progress.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [0, 1, 2] and all("/reward/T1_xy_tracking" in r for r in rows)


def test_networks_start_with_the_released_orthogonal_initialisation(robot):
    from genbot.envs import EnvConfig, LocomotionEnv

    env = LocomotionEnv(robot, EnvConfig(num_envs=16))
    cfg = expert_config("cpu")
    alg = make_runner(env, cfg, "cpu").alg
    for mlp, output_gain in ((alg.actor.mlp, 0.01), (alg.critic.mlp, 1.0)):
        linears = [m for m in mlp if isinstance(m, torch.nn.Linear)]
        for layer, gain in zip(linears[1:], (2**0.5, 2**0.5, output_gain)):
            w = layer.weight.detach()
            assert torch.allclose(w @ w.T, gain**2 * torch.eye(w.shape[0]), atol=1e-4 * max(gain**2, 1))
            assert not layer.bias.any()
    actions = alg.actor(env.get_observations())
    assert actions.abs().max() < 0.02  # the nominal pose, for every observation
    default = make_runner(env, expert_config("cpu", orthogonal_init=False), "cpu").alg.actor
    assert default(env.get_observations()).abs().max() > 0.05


def test_resume_continues_from_the_last_checkpoint(robot, run, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(run, out)
    with pytest.raises(GenbotError, match="--resume"):
        train_expert(robot, out, expert_config("cpu", **TINY), iterations=5)
    train_expert(robot, out, expert_config("cpu", **TINY), iterations=5, resume=True)
    rows = [json.loads(line) for line in (out / "progress.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [0, 1, 2, 3, 4]
    assert load_checkpoint(out / "latest.pt")["iter"] == 4


def test_bf16_update_only_where_native_and_recorded(robot, run, tmp_path):
    from genbot.experts.config import native_bf16

    def algorithm(path):
        return load_checkpoint(path)["infos"]["train_cfg"]["algorithm"]

    assert expert_config("paper").rsl_rl("cpu")["algorithm"]["use_mixed_precision"] is False
    assert algorithm(run / "latest.pt")["use_mixed_precision"] == native_bf16("cpu")
    for precision in (True, False):
        out = tmp_path / str(precision)
        train_expert(robot, out, expert_config("cpu", **TINY, mixed_precision=precision), iterations=2)
        state = load_checkpoint(out / "latest.pt")
        assert algorithm(out / "latest.pt")["use_mixed_precision"] is precision
        weights = [w for k, w in state["actor_state_dict"].items() if k.startswith("mlp.")]
        assert weights and all(w.dtype == torch.float32 and torch.isfinite(w).all() for w in weights)
        assert json.loads((out / "config.json").read_text())["precision"] == {"0": "bf16" if precision else "float32"}
    # resumed in the other precision: both stretches recorded
    train_expert(robot, tmp_path / "True", expert_config("cpu", **TINY, mixed_precision=False), iterations=3, resume=True)
    assert json.loads((tmp_path / "True" / "config.json").read_text())["precision"] == {"0": "bf16", "2": "float32"}


def test_bf16_rollout_and_update_see_the_same_policy(robot):
    """Before any gradient step, the bf16 update must recompute the rollout's distribution exactly
    (KL 0); a float32 rollout leaves a rounding-only KL behind."""
    from genbot.envs import EnvConfig, LocomotionEnv
    from genbot.experts.train import rollout

    # The preset's networks, with outputs and a std like a trained expert's, so rounding shows.
    small = dict(num_envs=16, num_steps_per_env=8, orthogonal_init=False, init_std=0.2)
    kls = {}
    for precision in (True, False):
        cfg = expert_config("cpu", **small, mixed_precision=precision)
        torch.manual_seed(0)
        env = LocomotionEnv(robot, EnvConfig(num_envs=16, seed=3))
        alg = make_runner(env, cfg, "cpu").alg
        alg.train_mode()
        rollout(alg, env, env.get_observations(), cfg, "cpu")
        kl = []
        for batch in alg.storage.mini_batch_generator(cfg.num_mini_batches, 1):
            with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):  # the update's passes
                alg.actor(batch.observations, stochastic_output=True)
                params = alg.actor.output_distribution_params
                kl.append(float(alg.actor.get_kl_divergence(batch.old_distribution_params, params).mean()))
        kls[precision] = max(kl)
    assert kls[True] == 0.0 and kls[False] > 0.0


def test_evaluate_gives_finite_per_robot_numbers(robot, run):
    result = evaluate(ExpertPolicy(run), robot, "quadruped/8", num_envs=8)
    assert np.isfinite(result.mean_return) and 0 <= result.mean_return <= 60
    assert len(result.returns) == 8 and 1 <= result.mean_length <= 1000
    assert len(result.pair_airborne) == 2 and all(0 <= share <= 1 for share in result.pair_airborne)
    with pytest.raises(GenbotError, match="joints"):
        evaluate(ExpertPolicy(run), import_robot("hexapod/8"), "hexapod/8", num_envs=2)


def test_a_standing_robot_rarely_lifts_a_foot_pair(robot):
    # Zero actions hold the nominal pose until pushes and randomised gains topple it (~150 steps).
    result = evaluate(NominalPosePolicy(), robot, "quadruped/8", num_envs=8)
    assert result.mean_length > 50
    assert max(result.pair_airborne) < 0.05


def test_collect_reads_back_bit_exact_and_resumes(robot, run, tmp_path):
    policy = ExpertPolicy(run)
    cfg = CollectConfig(steps=120, num_envs=8)
    path = collect(policy, robot, tmp_path / "a.h5", cfg, "quadruped/8")
    data = read(path)
    assert data["joint_obs"].shape == (120, 8, 12, 3) and data["actions"].shape == (120, 8, 12)
    np.testing.assert_array_equal(data["joint_descriptors"], robot.joint_descriptors)
    # The same deterministic rollout, recorded in memory, equals the file bit for bit.
    from genbot.envs import EnvConfig, LocomotionEnv

    env = LocomotionEnv(robot, EnvConfig(num_envs=8, seed=cfg.seed, fixed_curriculum=1.0))
    for t in range(120):
        urma = env.urma_observations()
        assert np.array_equal(urma["joint_obs"].numpy(), data["joint_obs"][t])
        assert np.array_equal(urma["general_obs"].numpy(), data["general_obs"][t])
        actions = policy.act(env)
        assert np.array_equal(actions.numpy(), data["actions"][t])
        env.step(actions)

    def interrupt(step):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        collect(policy, robot, tmp_path / "b.h5", CollectConfig(steps=150, num_envs=4, float16=True, compression="gzip"), "quadruped/8", on_block=interrupt)
    partial = tmp_path / "b.h5.partial"
    assert partial.exists() and not (tmp_path / "b.h5").exists()
    with h5py.File(partial) as f:
        assert f.attrs["steps_written"] == 100
    collect(policy, robot, tmp_path / "b.h5", CollectConfig(steps=150, num_envs=4, float16=True, compression="gzip"), "quadruped/8")
    info = validate(tmp_path / "b.h5")
    assert info["dtype"] == "float16" and info["compression"] == "gzip" and not partial.exists()
    assert read(tmp_path / "b.h5")["dones"][99].all()  # the resume restarted every episode there
    # A complete file is reused only for the same request; anything else is one error line.
    assert collect(policy, robot, tmp_path / "a.h5", cfg, "quadruped/8") == tmp_path / "a.h5"
    with pytest.raises(GenbotError, match="exists with other settings: robot 'quadruped/8' \\(asked 'hexapod/8'\\)"):
        collect(policy, robot, tmp_path / "a.h5", cfg, "hexapod/8")
    with pytest.raises(GenbotError, match="steps 120 \\(asked 60\\).*--overwrite"):
        collect(policy, robot, tmp_path / "a.h5", CollectConfig(steps=60, num_envs=8), "quadruped/8")
    collect(policy, robot, tmp_path / "a.h5", CollectConfig(steps=60, num_envs=8), "quadruped/8", overwrite=True)
    assert validate(tmp_path / "a.h5")["steps"] == 60


def test_validate_rejects_truncated_foreign_and_partial_files(tmp_path, robot, run):
    path = collect(ExpertPolicy(run), robot, tmp_path / "ok.h5", CollectConfig(steps=10, num_envs=2), "quadruped/8")
    (tmp_path / "cut.h5").write_bytes(path.read_bytes()[:2000])
    with pytest.raises(GenbotError, match="not a readable HDF5"):
        validate(tmp_path / "cut.h5")
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(GenbotError, match="not a GenBot demonstration"):
        validate(tmp_path / "foreign.h5")
    shutil.copy(path, tmp_path / "half.h5")
    with h5py.File(tmp_path / "half.h5", "r+") as f:
        f.attrs["steps_written"] = 5
    with pytest.raises(GenbotError, match="incomplete"):
        validate(tmp_path / "half.h5")
    with pytest.raises(GenbotError, match="not found"):
        validate(tmp_path / "none.h5")


def test_local_executor_trains_two_robots_then_skips_them(tmp_path):
    ids = ["quadruped/0008", "hexapod/0008"]
    rows = run_experts(ids, tmp_path, "cpu", StageResources(workers=2), iterations=2, overrides=TINY)
    assert [r["status"] for r in rows] == ["trained", "trained"], rows
    assert (tmp_path / "hexapod" / "0008" / "metrics.json").is_file()
    rows = run_experts(ids, tmp_path, "cpu", StageResources(workers=2), iterations=2, overrides=TINY)
    assert [r["status"] for r in rows] == ["skipped (done)"] * 2


def test_a_failing_robot_does_not_stop_the_others(tmp_path):
    (tmp_path / "quadruped" / "0000").mkdir(parents=True)
    (tmp_path / "quadruped" / "0000" / "latest.pt").write_text("not a checkpoint")  # resume will fail
    rows = run_experts(["quadruped/0000", "quadruped/0001"], tmp_path, "cpu", iterations=1, overrides=TINY)
    assert rows[0]["status"].startswith("failed") and rows[1]["status"] == "trained"


def test_play_writes_a_video(run, robot, tmp_path):
    os.environ.setdefault("MUJOCO_GL", "egl")
    from genbot.experts.play import play

    try:
        out = play(ExpertPolicy(run), robot, tmp_path / "v.mp4", steps=20, width=160, height=120)
    except Exception as e:  # no EGL/OSMesa on this machine
        pytest.skip(f"offscreen rendering unavailable: {e}")
    assert out.stat().st_size > 1000


def test_a_kill_between_checkpoints_resumes_without_duplicate_progress_rows(robot, run, tmp_path):
    out = tmp_path / "killed"
    shutil.copytree(run, out)
    (out / "metrics.json").unlink()  # killed after iteration 2 was logged...
    state = load_checkpoint(out / "checkpoints" / "model_2.pt")
    torch.save(state, out / "latest.pt")  # ...but its last checkpoint is iteration 1's
    with open(out / "progress.jsonl", "a") as f:
        f.write('{"iteration": 3, "cut by the ki')
    train_expert(robot, out, expert_config("cpu", **TINY), iterations=4, resume=True)
    rows = [json.loads(line) for line in (out / "progress.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [0, 1, 2, 3]
    with pytest.raises(GenbotError, match="asks for no more"):
        train_expert(robot, out, expert_config("cpu", **TINY), iterations=3, resume=True)


def test_an_interrupt_saves_the_last_finished_iteration_only(robot, tmp_path):
    import signal

    out = tmp_path / "interrupted"

    def interrupt_during_iteration_one(row):
        if row["iteration"] == 1:
            signal.raise_signal(signal.SIGINT)  # arrives after iteration 1 finished, before 2 starts

    with pytest.raises(KeyboardInterrupt):
        train_expert(robot, out, expert_config("cpu", **{**TINY, "save_interval": 100}), iterations=5,
                     on_iteration=interrupt_during_iteration_one)
    assert load_checkpoint(out / "latest.pt")["iter"] == 1 and not (out / "metrics.json").exists()
    rows = [json.loads(line) for line in (out / "progress.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [0, 1]


def test_validate_finds_a_non_finite_value_anywhere_and_distill_stops_on_it(tmp_path, robot, run, monkeypatch):
    from genbot.distill.train import distill
    from genbot.distill.config import DistillConfig
    from genbot.policy.config import URMA_PRESETS

    path = collect(ExpertPolicy(run), robot, tmp_path / "ok.h5", CollectConfig(steps=150, num_envs=4), "quadruped/8")
    for name, index, where in (("actions", (50, 1, 0), "actions at step 50, env 1"), ("joint_obs", (120, 3, 2, 1), "joint_obs at step 120, env 3")):
        bad = tmp_path / f"bad_{name}.h5"
        shutil.copy(path, bad)
        with h5py.File(bad, "r+") as f:
            f[name][index] = np.nan if name == "actions" else np.inf
        with pytest.raises(GenbotError, match=where):
            validate(bad)
    from genbot.distill import data

    monkeypatch.setattr(data, "validate", lambda p: None)  # feed the loss the NaN that validate would refuse
    cfg = DistillConfig(mode="mixed", epochs=2, batch_size=8, slice_steps=50, slice_envs=4, val_steps=50, buffer_slices=4,
                        repeat=1, model=URMA_PRESETS["tiny"])
    with pytest.raises(GenbotError, match="non-finite loss"):
        distill([tmp_path / "bad_actions.h5"], tmp_path / "student", cfg)
    assert not (tmp_path / "student" / "metrics.json").exists()


def test_collect_refuses_non_finite_samples_and_keeps_nothing(tmp_path, robot):
    class NaNPolicy:
        name = "nan"

        def act(self, env):
            return torch.full((env.num_envs, env.num_actions), float("nan"))

    with pytest.raises(GenbotError, match="non-finite"):
        collect(NaNPolicy(), robot, tmp_path / "x.h5", CollectConfig(steps=20, num_envs=4), "quadruped/8")
    assert sorted(p.name for p in tmp_path.iterdir()) == []
