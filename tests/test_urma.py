"""URMA: exact size, masking, distillation on real collected data, ONNX, DDP."""

from dataclasses import replace

import h5py
import numpy as np
import pytest
import torch

from genbot.data.demos import collect
from genbot.data.config import CollectConfig
from genbot.distill.data import SliceLoader, make_slices, open_robots
from genbot.distill.objective import perturb_description
from genbot.distill.train import distill, evaluate_loss
from genbot.distill.config import DistillConfig
from genbot.errors import GenbotError
from genbot.experts.config import expert_config
from genbot.experts.policy import ExpertPolicy
from genbot.experts.train import train_expert
from genbot.generate.importer import import_robot
from genbot.io import read_jsonl
from genbot.policy.urma import URMA, pad_batch, parameter_count
from genbot.policy.config import URMA_PRESETS, URMAConfig

SMALL = URMAConfig(mask_dim=16, joint_latent_dim=4, general_latent_dim=16, core_dims=(64, 32, 32), action_description_dim=32, decoder_dim=32)


def test_default_size_is_the_papers():
    assert parameter_count(URMA()) == 2_107_365
    assert parameter_count(URMA(SMALL)) < 50_000


def test_padded_batch_equals_each_robot_alone():
    torch.manual_seed(0)
    model = URMA()
    items = [(torch.randn(j, 18), torch.randn(b, j, 3), torch.randn(b, 20)) for j, b in ((8, 3), (19, 2), (30, 4))]
    d, o, g, mask = pad_batch(items)
    padded = model(d, o, g, mask)
    row = 0
    for dj, oj, gj in items:
        b, j = oj.shape[:2]
        torch.testing.assert_close(padded[row : row + b, :j], model(dj, oj, gj), atol=1e-5, rtol=0)
        assert (padded[row : row + b, j:] == 0).all()
        row += b
    # Garbage in the padded joints changes nothing.
    o2 = o.clone()
    o2[~mask] = 1e3
    torch.testing.assert_close(model(d, o2, g, mask), padded)


def test_a_segmented_mixed_batch_equals_the_per_sample_padded_computation():
    from genbot.distill.data import Batch, MixedBatch
    from genbot.distill.objective import batch_loss

    torch.manual_seed(1)
    model = URMA()
    items = [(torch.randn(j, 18), torch.randn(b, j, 3), torch.randn(b, 20)) for j, b in ((12, 5), (18, 3), (23, 4))]
    targets = [torch.randn(o.shape[0], d.shape[0]) for d, o, _ in items]
    segments = model([d for d, _, _ in items], [o for _, o, _ in items], [g for _, _, g in items])
    d, o, g, mask = pad_batch(items)
    padded = model(d, o, g, mask)
    row = 0
    for seg, (dj, oj, _) in zip(segments, items):
        b, j = oj.shape[:2]
        torch.testing.assert_close(seg, padded[row : row + b, :j], atol=1e-5, rtol=0)
        row += b
    # The loss and its gradient match the padded, masked batch's.
    mixed = MixedBatch([Batch(dj, oj, gj, t, None, k) for k, ((dj, oj, gj), t) in enumerate(zip(items, targets))])
    padded_targets = torch.zeros_like(padded)
    row = 0
    for t in targets:
        padded_targets[row : row + len(t), : t.shape[1]] = t
        row += len(t)
    grads = []
    for loss in (lambda: batch_loss(model, mixed), lambda: batch_loss(model, Batch(d, o, g, padded_targets, mask, None))):
        model.zero_grad()
        value = loss()
        value.backward()
        grads.append((value.detach(), torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None])))
    torch.testing.assert_close(grads[0][0], grads[1][0], atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(grads[0][1], grads[1][1], atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("size", ["paper", "cpu"])
def test_segments_of_one_joint_count_run_stacked_with_the_same_numbers(size):
    """Mixed batches stack the segments of each joint count (rows padded to the group's largest):
    interleaved joint counts, uneven segment sizes, folded (many rows) and unfolded (one row)
    groups give each segment's actions alone, and the loss's gradient of the per-sample padded batch."""
    torch.manual_seed(2)
    model = URMA(URMA_PRESETS[size])
    shapes = ((12, 30), (8, 3), (12, 7), (16, 1), (12, 1), (8, 25), (16, 1), (20, 9))
    items = [(torch.randn(j, 18), torch.randn(b, j, 3), torch.randn(b, 20)) for j, b in shapes]
    segments = model.forward_segments([d for d, _, _ in items], [o for _, o, _ in items], [g for _, _, g in items])
    for seg, (dj, oj, gj) in zip(segments, items):
        torch.testing.assert_close(seg, model(dj, oj, gj), atol=1e-5, rtol=0)
    targets = [torch.randn(o.shape[0], d.shape[0]) for d, o, _ in items]
    d, o, g, mask = pad_batch(items)
    padded_targets = torch.zeros(len(o), d.shape[1])
    row = 0
    for t in targets:
        padded_targets[row : row + len(t), : t.shape[1]] = t
        row += len(t)
    grads = []
    for loss in (lambda: sum(((y - t) ** 2).sum() for y, t in zip(model.forward_segments([i[0] for i in items], [i[1] for i in items],
                                                                                        [i[2] for i in items]), targets)),
                 lambda: (((model(d, o, g, mask) - padded_targets) ** 2) * mask).sum()):
        model.zero_grad()
        loss().backward()
        grads.append(torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None]))
    torch.testing.assert_close(grads[0], grads[1], atol=1e-4, rtol=1e-4)


def test_a_per_robot_window_in_one_pass_equals_accumulating_its_mini_batches():
    """The 8 one-robot mini-batches of a `per-robot` optimizer step run as one segmented pass, one
    segment per robot (robot 0 gives two), with the core's first layer folded into the attention
    (64 rows > J / (1 - J / M)); the loss and the gradient equal accumulating the 8 mini-batches
    one by one on the unfolded path (per-sample descriptors)."""
    from genbot.distill.data import Batch
    from genbot.distill.objective import masked_mse, window_loss

    torch.manual_seed(2)
    model = URMA()
    descriptors = [torch.randn(j, 18) for j in (12, 12, 18, 23, 8, 20, 16)]
    window = [Batch(descriptors[k], torch.randn(64, len(descriptors[k]), 3), torch.randn(64, 20), torch.randn(64, len(descriptors[k])), None, k)
              for k in (0, 1, 2, 3, 0, 4, 5, 6)]
    model.zero_grad()
    folded = window_loss(model, window)
    folded.backward()
    grad_folded = torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None])
    model.zero_grad()
    accumulated = 0.0
    for b in window:
        loss = masked_mse(model(b.d.expand(64, *b.d.shape), b.joint_obs, b.general_obs), b.actions, None) / len(window)
        loss.backward()
        accumulated += loss.item()
    grad_accumulated = torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None])
    assert abs(folded.item() - accumulated) < 1e-5
    torch.testing.assert_close(grad_folded, grad_accumulated, atol=1e-5, rtol=1e-4)


def test_latents_are_exposed():
    model = URMA()
    d, o, g = torch.randn(12, 18), torch.randn(5, 12, 3), torch.randn(5, 20)
    z, states = model.encode(d, o, g)
    assert z.shape == (5, 256) and states.shape == (5, 12, 24)
    assert model.description_latents(d).shape == (12, 3 * 128)
    assert model.action_log_std(d).shape == (12,)


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """Real demonstrations of two briefly trained experts with different joint counts."""
    root = tmp_path_factory.mktemp("demos")
    files = []
    for rid in ("quadruped/8", "hexapod/8"):
        robot = import_robot(rid)
        run = root / rid.replace("/", "_")
        train_expert(robot, run, expert_config("cpu", num_envs=16, num_steps_per_env=8, hidden_dims=(32,), save_interval=1), iterations=1)
        files.append(collect(ExpertPolicy(run), robot, root / f"{rid.replace('/', '_')}.h5", CollectConfig(steps=60, num_envs=16), rid))
    return files


@pytest.mark.parametrize("mode,size", [("per-robot", "small"), ("mixed", "small"), ("per-robot", "cpu")])
def test_distillation_lowers_validation_loss(demos, tmp_path, mode, size):
    """Both batching modes, and the CPU study's own student size (`cpu`: its quadruped segments of
    16-32 rows take the folded first layer, the 18-joint hexapod's the plain one)."""
    model = SMALL if size == "small" else URMA_PRESETS[size]
    cfg = DistillConfig(mode=mode, epochs=4, batch_size=16, accumulation=2, slice_steps=10, slice_envs=8, buffer_slices=4,
                        repeat=1, val_steps=10, learning_rate=1e-3, model=model)
    robots = open_robots(demos)
    val = SliceLoader(robots, make_slices(robots, "val", 10, 8, 10), "per-robot", 64, 4, 1, shuffle=False)
    torch.manual_seed(cfg.seed)
    before = evaluate_loss(URMA(model), val, "cpu")
    metrics = distill(demos, tmp_path / mode, cfg)
    assert metrics["best_val_loss"] < 0.7 * (sum(before.values()) / len(before))
    assert (tmp_path / mode / "best.pt").is_file() and (tmp_path / mode / "latest.pt").is_file()
    assert set(metrics["robots"]) == {"quadruped/8", "hexapod/8"}


def test_the_distill_command_takes_the_idle_cores_by_default(demos, tmp_path, monkeypatch, capsys):
    """`genbot distill` (the paper-size student) runs on `--threads auto`: the cores idle when it
    starts (`genbot.cpu_threads.auto_threads`), recorded in each epoch's row; a number overrides it."""
    from genbot import cpu_threads
    from genbot.cli import main

    monkeypatch.setattr(cpu_threads, "auto_threads", lambda seconds=0.3: 2)
    common = ["--data", str(demos[0].parent), "--epochs", "1", "--batch-size", "16", "--buffer-slices", "4", "--repeat", "1"]
    for extra, threads in (([], 2), (["--threads", "1"], 1)):
        out = tmp_path / f"t{threads}"
        assert main(["distill", *common, "--out", str(out), *extra]) in (0, None)
        assert [row["threads"] for row in read_jsonl(out / "progress.jsonl")] == [threads]
        assert f"{threads} torch thread" in capsys.readouterr().out


def test_distillation_resumes(demos, tmp_path):
    """Also: a CPU distillation trains on one torch thread by default (`genbot.cpu_threads`), records
    the count in each epoch's row, and hands the caller's count back, even after an error."""
    cfg = DistillConfig(epochs=2, batch_size=16, accumulation=2, slice_steps=10, slice_envs=8, buffer_slices=4, repeat=1, val_steps=10, model=SMALL)
    caller = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        distill(demos, tmp_path, cfg)
        assert torch.get_num_threads() == 2
        with pytest.raises(GenbotError, match="--resume"):
            distill(demos, tmp_path, cfg)
        assert torch.get_num_threads() == 2
        metrics = distill(demos, tmp_path, DistillConfig(**{**cfg.__dict__, "epochs": 3}), resume=True, threads=None)
    finally:
        torch.set_num_threads(caller)
    assert [h["threads"] for h in metrics["history"]] == [1, 1, 2]
    assert [h["epoch"] for h in metrics["history"]] == [0, 1, 2]  # the epochs before the resume are kept
    # the cost counts every epoch, the resumed run's earlier ones included
    assert metrics["samples"] == sum(h["samples"] for h in metrics["history"]) > 0
    assert metrics["train_seconds"] == pytest.approx(sum(h["train_seconds"] for h in metrics["history"]))


def test_a_resumed_distillation_trains_as_an_unbroken_one(demos, tmp_path):
    """Stopped after its first epoch's checkpoint and resumed, a run with description noise ends on
    the very weights of one that never stopped: data order and noise restart from (seed, epoch)."""
    cfg = DistillConfig(mode="mixed", epochs=2, batch_size=16, accumulation=2, slice_steps=10, slice_envs=8, buffer_slices=4, repeat=1,
                        val_steps=10, model=SMALL, description_noise=0.1)
    distill(demos, tmp_path / "unbroken", cfg)

    class Stop(Exception):
        pass

    def stop_in_second_epoch(row: dict) -> None:
        if row["epoch"] == 1:
            raise Stop

    with pytest.raises(Stop):
        distill(demos, tmp_path / "broken", cfg, on_step=stop_in_second_epoch)
    distill(demos, tmp_path / "broken", cfg, resume=True)
    unbroken, resumed = (torch.load(tmp_path / d / "latest.pt", weights_only=False)["model"] for d in ("unbroken", "broken"))
    assert all(torch.equal(unbroken[k], resumed[k]) for k in unbroken)


def test_description_noise_perturbs_only_the_description(demos):
    """Each robot part gets its own draw, shared by its rows; proprioception, command and actions
    are untouched; the relative spread is sigma; sigma 0 is the identity."""
    from genbot import spec

    robots = open_robots(demos)
    loader = SliceLoader(robots, make_slices(robots, "train", 10, 8, 10), "mixed", 4096, 4, 1, seed=0)
    batch = next(iter(loader))
    g = torch.Generator().manual_seed(0)
    assert perturb_description(batch, 0.0, g) is batch
    noisy = perturb_description(batch, 0.2, g)
    k = spec.GENERAL_VARYING_DIM
    for before, after in zip(batch.parts, noisy.parts):
        assert torch.equal(before.joint_obs, after.joint_obs) and torch.equal(before.actions, after.actions)
        assert torch.equal(before.general_obs[:, :k], after.general_obs[:, :k])
        nonzero = before.d != 0
        ratio = after.d[nonzero] / before.d[nonzero]
        assert 0.1 < float((ratio - 1).std()) < 0.3
        constants = after.general_obs[:, k:] / before.general_obs[:, k:].where(before.general_obs[:, k:] != 0, torch.ones(()))
        assert torch.allclose(constants, constants[:1].expand_as(constants))  # one draw per robot, not per row
        assert not torch.allclose(after.general_obs[:, k:], before.general_obs[:, k:])


def test_distillation_with_description_noise_records_it(demos, tmp_path):
    cfg = DistillConfig(mode="mixed", epochs=1, batch_size=16, accumulation=2, slice_steps=10, slice_envs=8, buffer_slices=4, repeat=1,
                        val_steps=10, model=SMALL, description_noise=0.1)
    metrics = distill(demos, tmp_path, cfg)
    assert metrics["best_val_loss"] is not None
    assert torch.load(tmp_path / "best.pt", weights_only=False)["config"]["description_noise"] == 0.1


def test_loader_ram_is_bounded_by_the_buffer(demos):
    robots = open_robots(demos)
    loader = SliceLoader(robots, make_slices(robots, "train", 10, 8, 10), "per-robot", 16, 2, 2, seed=0)
    batches = list(loader)
    assert {b.robot for b in batches} == {0, 1}
    assert sum(len(b.actions) for b in batches) == 2 * sum(50 * 16 for _ in robots)  # every sample twice
    assert all(b.d.shape == (robots[b.robot].num_joints, 18) for b in batches)


def test_onnx_round_trip_on_several_joint_counts(tmp_path):
    from genbot.policy.export import OnnxPolicyRunner, export_onnx

    torch.manual_seed(0)
    model = URMA().eval()
    path = export_onnx(model, tmp_path / "urma.onnx")
    runner = OnnxPolicyRunner(path)
    assert "observation_layout" in runner.metadata
    for j in (8, 19, 30):
        d, o, g = torch.randn(3, j, 18), torch.randn(3, j, 3), torch.randn(3, 20)
        with torch.no_grad():
            expected = model(d, o, g).numpy()
        np.testing.assert_allclose(runner(d.numpy(), o.numpy(), g.numpy()), expected, atol=1e-5)


def test_corrupt_or_mismatched_dataset(demos, tmp_path):
    cut = tmp_path / "cut.h5"
    cut.write_bytes(demos[0].read_bytes()[:4096])
    with pytest.raises(GenbotError, match="not a readable HDF5"):
        open_robots([cut])
    bad = tmp_path / "bad.h5"
    bad.write_bytes(demos[0].read_bytes())
    with h5py.File(bad, "r+") as f:
        del f["joint_descriptors"]
        f["joint_descriptors"] = np.zeros((5, 18), dtype=np.float32)
    with pytest.raises(GenbotError, match="joint_descriptors"):
        open_robots([bad])


def test_urma_student_runs_in_the_evaluation_protocol(demos, tmp_path):
    from genbot.experts.evaluate import evaluate
    from genbot.policy.student import load_policy

    cfg = DistillConfig(epochs=1, batch_size=16, accumulation=2, slice_steps=10, slice_envs=8, buffer_slices=4, repeat=1, val_steps=10, model=SMALL)
    distill(demos, tmp_path, cfg)
    policy = load_policy(tmp_path)
    for rid in ("humanoid/12", "hexapod/8"):  # any robot, including one it never saw
        result = evaluate(policy, import_robot(rid), rid, num_envs=4)
        assert np.isfinite(result.mean_return)


@pytest.mark.slow
def test_a_study_student_trains_as_ddp_on_two_cpu_processes(demos, tmp_path):
    """The study's distillation task with nproc 2: one torchrun job (gloo), rank 0 writing the
    student, a rerun skipping it. Each rank takes half of every batch, so the job trains on the
    samples one process does, in the same optimizer steps."""
    from genbot.study.jobs import DistillTask, distill_task

    cfg = DistillConfig(epochs=1, batch_size=16, slice_steps=10, slice_envs=8, buffer_slices=4, repeat=1, val_steps=10, model=SMALL)
    task = DistillTask(tuple(str(d) for d in demos), str(tmp_path / "ddp"), cfg, nproc=2)
    assert distill_task(task)["status"] == "distilled (DDP, 2 processes)"
    assert (tmp_path / "ddp" / "best.pt").is_file()
    (ddp,) = read_jsonl(tmp_path / "ddp" / "progress.jsonl")
    assert distill_task(task)["status"] == "skipped (done)"
    assert distill_task(replace(task, out=str(tmp_path / "one"), nproc=1))["status"] == "distilled"
    (one,) = read_jsonl(tmp_path / "one" / "progress.jsonl")
    assert ddp["samples"] == one["samples"] > 0 and ddp["updates"] == one["updates"] > 0
