"""Expert demonstrations as HDF5, one file per robot, in the URMA layout.

Per step and env: the joint observations o_j [J, 3], the varying part of o_g [9] (trunk angular
velocity, command, gravity) and the expert's raw actions [J] (before the action scale), plus the
done flag. Once per robot: the joint descriptors d_j [J, 18] and the constant part of o_g [11].
The paper stored d_j and the constants in every sample (21J + 20 floats of observation); storing
them once cuts a sample to 3J + 9 (+ J actions). Datasets are chunked by (100 steps, 128 envs),
the distillation loader's slice, optionally float16 and compressed.

Files are written as `<name>.partial` and renamed when complete; an interrupted collection
resumes from the last complete 100-step block of the partial file.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, replace
from pathlib import Path
from typing import Callable

import h5py
import numpy as np

from genbot import spec
from genbot.data.config import CollectConfig
from genbot.envs import EnvConfig, LocomotionEnv
from genbot.errors import GenbotError
from genbot.experts.policy import Policy
from genbot.experts.run_config import policy_env_config
from genbot.generate.robot import RobotModel

SCHEMA = "genbot-demonstrations"
SCHEMA_VERSION = 1
BLOCK_STEPS = 100  # steps per chunk and per resumable block
CHUNK_ENVS = 128
PER_STEP = ("joint_obs", "general_obs", "actions", "dones")
PER_ROBOT = ("joint_descriptors", "general_constants")


def bytes_per_sample(num_joints: int, float_bytes: int = 4) -> dict[str, int]:
    """Observation + action bytes of one (step, env) sample in this layout and in the paper's."""
    ours = float_bytes * (spec.JOINT_OBS_DIM * num_joints + spec.GENERAL_VARYING_DIM + num_joints) + 1  # + done flag
    paper = float_bytes * ((spec.JOINT_OBS_DIM + spec.DESCRIPTOR_DIM) * num_joints + spec.GENERAL_DIM + num_joints)
    return {"genbot": ours, "paper": paper}


def _create(path: Path, cfg: CollectConfig, robot: RobotModel, source: str, policy_name: str) -> h5py.File:
    j = robot.description.num_joints
    dtype = np.float16 if cfg.float16 else np.float32
    chunk_envs = min(CHUNK_ENVS, cfg.num_envs)
    chunk_steps = min(BLOCK_STEPS, cfg.steps)
    f = h5py.File(path, "w")
    f.attrs.update(
        schema=SCHEMA, schema_version=SCHEMA_VERSION, robot=source, robot_class=robot.description.robot_class,
        num_joints=j, steps=cfg.steps, num_envs=cfg.num_envs, steps_written=0, policy=policy_name,
        joint_names=np.array(robot.description.joint_names, dtype=h5py.string_dtype()), seed=cfg.seed,
        observation_layout=json.dumps(spec.layout()),
    )
    shapes = {"joint_obs": (j, spec.JOINT_OBS_DIM), "general_obs": (spec.GENERAL_VARYING_DIM,), "actions": (j,), "dones": ()}
    for name, tail in shapes.items():
        f.create_dataset(
            name, shape=(cfg.steps, cfg.num_envs, *tail), dtype=bool if name == "dones" else dtype,
            chunks=(chunk_steps, chunk_envs, *tail), compression=cfg.compression,
        )
    f.create_dataset("joint_descriptors", data=robot.joint_descriptors.astype(np.float32))
    f.create_dataset("general_constants", data=robot.general_constants.astype(np.float32))
    return f


def collect(
    policy: Policy, robot: RobotModel, out: Path, cfg: CollectConfig, source: str,
    on_block: Callable[[int], None] | None = None, overwrite: bool = False, env_config: EnvConfig | None = None,
) -> Path:
    """Roll out `policy` deterministically at curriculum 1 and write `out` (resuming a partial file).

    An existing complete file is reused only if it records the same robot, steps, envs and precision; otherwise one error line (or `overwrite`). A resumed partial file continues with
    fresh episodes, so the last step before the resume is marked done in every env.
    """
    out = Path(out)
    partial = out.with_name(out.name + ".partial")
    # The policy is recorded by path, which moves with its folder, so it is not compared.
    wanted = {"robot": source, "steps": cfg.steps, "num_envs": cfg.num_envs, "dtype": "float16" if cfg.float16 else "float32"}
    if out.exists() and not overwrite:
        validate(out)
        with h5py.File(out, "r") as f:
            found = {"robot": str(f.attrs["robot"]), "steps": int(f.attrs["steps"]), "num_envs": int(f.attrs["num_envs"]),
                     "dtype": str(f["actions"].dtype)}
        if found != wanted:
            diff = ", ".join(f"{k} {found[k]!r} (asked {wanted[k]!r})" for k in wanted if found[k] != wanted[k])
            raise GenbotError(f"collect {out}: exists with other settings: {diff}; pass --overwrite or choose another --out")
        return out
    start = 0
    if partial.exists():
        f = None
        try:
            f = h5py.File(partial, "r+")
            same = (int(f.attrs["steps"]), int(f.attrs["num_envs"]), str(f.attrs["robot"]),
                    str(f["actions"].dtype)) == tuple(wanted[k] for k in ("steps", "num_envs", "robot", "dtype"))
            start = int(f.attrs["steps_written"]) if same and not overwrite else -1
            if start > 0:
                f["dones"][start - 1] = True  # the episodes restart here
        except (OSError, KeyError, ValueError):  # truncated, or not this schema: start over
            start = -1
        if start <= 0:
            if f is not None:
                f.close()
            partial.unlink()
            start = 0
    out.parent.mkdir(parents=True, exist_ok=True)
    # The MDP the expert was trained in (its run config, where recorded) at curriculum 1.
    base = policy_env_config(policy, env_config)
    env_cfg = replace(base, num_envs=cfg.num_envs, backend=cfg.backend, device=cfg.device, seed=cfg.seed, fixed_curriculum=1.0)
    if start == 0:
        f = _create(partial, cfg, robot, source, policy.name)
        f.attrs["env_config"] = json.dumps(asdict(env_cfg))
    env = LocomotionEnv(robot, replace(env_cfg, seed=cfg.seed + start))
    try:
        step = start
        while step < cfg.steps:
            block = min(BLOCK_STEPS, cfg.steps - step)
            buffers = {k: [] for k in PER_STEP}
            for _ in range(block):
                urma = env.urma_observations()
                joint_obs, general_obs = urma["joint_obs"].cpu().numpy(), urma["general_obs"].cpu().numpy()
                actions = policy.act(env)
                _, _, done, _ = env.step(actions)
                buffers["joint_obs"].append(joint_obs)
                buffers["general_obs"].append(general_obs)
                buffers["actions"].append(actions.cpu().numpy())
                buffers["dones"].append(done.cpu().numpy())
            arrays = {name: np.stack(values) for name, values in buffers.items()}
            for name in ("joint_obs", "general_obs", "actions"):
                if not np.isfinite(arrays[name]).all():
                    raise GenbotError(f"collect {out}: non-finite {name} in steps {step}-{step + block - 1}; nothing was written")
            for name, values in arrays.items():
                f[name][step : step + block] = values
            step += block
            f.attrs["steps_written"] = step
            f.flush()
            if on_block is not None:
                on_block(step)
    except GenbotError:  # non-finite samples: nothing of this collection is kept (an interrupt keeps it to resume)
        f.close()
        partial.unlink(missing_ok=True)
        raise
    finally:
        f.close()
    os.replace(partial, out)
    return out


def validate(path: Path) -> dict[str, object]:
    """Check a demonstration file; a clear GenbotError for truncated, partial or foreign files."""
    path = Path(path)
    if not path.is_file():
        raise GenbotError(f"dataset {path}: not found")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("schema") != SCHEMA:
                raise GenbotError(f"dataset {path}: not a GenBot demonstration file (schema {f.attrs.get('schema')!r})")
            version = int(f.attrs["schema_version"])
            if version != SCHEMA_VERSION:
                raise GenbotError(f"dataset {path}: schema version {version}, this GenBot reads {SCHEMA_VERSION}")
            missing = [k for k in PER_STEP + PER_ROBOT if k not in f]
            if missing:
                raise GenbotError(f"dataset {path}: missing datasets {', '.join(missing)}")
            steps, envs, j = int(f.attrs["steps"]), int(f.attrs["num_envs"]), int(f.attrs["num_joints"])
            if int(f.attrs["steps_written"]) != steps:
                raise GenbotError(f"dataset {path}: incomplete ({int(f.attrs['steps_written'])} of {steps} steps written)")
            expected = {"joint_obs": (steps, envs, j, spec.JOINT_OBS_DIM), "general_obs": (steps, envs, spec.GENERAL_VARYING_DIM), "actions": (steps, envs, j),
                        "dones": (steps, envs), "joint_descriptors": (j, spec.DESCRIPTOR_DIM),
                        "general_constants": (spec.GENERAL_CONSTANT_DIM,)}
            for name, shape in expected.items():
                if f[name].shape != shape:
                    raise GenbotError(f"dataset {path}: {name} has shape {f[name].shape}, expected {shape}")
            first_nonfinite(f, path, steps)
            return {"robot": str(f.attrs["robot"]), "steps": steps, "num_envs": envs, "num_joints": j,
                    "dtype": str(f["actions"].dtype), "compression": f["actions"].compression}
    except OSError as e:
        raise GenbotError(f"dataset {path}: not a readable HDF5 file ({e})") from None
    except KeyError as e:
        raise GenbotError(f"dataset {path}: missing attribute {e}") from None


def first_nonfinite(f: h5py.File, path: Path, steps: int) -> None:
    """Scan every float array in blocks of BLOCK_STEPS steps (memory stays flat) and name the first
    non-finite value: a NaN anywhere would turn a distillation's loss into NaN."""
    for name in ("joint_descriptors", "general_constants"):
        if not np.isfinite(f[name][()]).all():
            raise GenbotError(f"dataset {path}: non-finite values in {name}")
    for start in range(0, steps, BLOCK_STEPS):
        for name in ("joint_obs", "general_obs", "actions"):
            block = f[name][start : start + BLOCK_STEPS]
            bad = ~np.isfinite(block)
            if bad.any():
                step, env = np.argwhere(bad)[0][:2]
                raise GenbotError(f"dataset {path}: non-finite {name} at step {start + step}, env {env}")


def read(path: Path) -> dict[str, np.ndarray]:
    validate(path)
    with h5py.File(path, "r") as f:
        return {k: f[k][()] for k in PER_STEP + PER_ROBOT}


