"""Zoo entries: add (convert, evaluate, hash, write the manifest entry), look up, load, verify."""

from __future__ import annotations

import datetime
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from genbot.errors import GenbotError
from genbot.experts.config import PRESETS
from genbot.experts.protocol import EvalProtocol
from genbot.experts.run_config import ENTRY_FILE
from genbot.generate.variants import RobotId
from genbot.host import machine_line, project_commit
from genbot.io import atomic_dir, atomic_torch_save, atomic_write_json, read_json, read_jsonl
from genbot.policy.config import BEST_CHECKPOINT

PREFIX = "zoo:"
ENTRY = ENTRY_FILE
ACTOR = "actor.safetensors"
URMA_FILE = "urma.safetensors"
ONNX_FILE = "urma.onnx"
STATE_FILE = "state.safetensors"  # a full PPO state (`training_state`)
KINDS = ("expert", "student", "unfinished")


def default_root() -> Path:
    """`$GENBOT_ZOO`, else the repository's `zoo/` (beside `src/`), else `./zoo`."""
    if os.environ.get("GENBOT_ZOO"):
        return Path(os.environ["GENBOT_ZOO"])
    repo = Path(__file__).resolve().parents[3] / "zoo"
    return repo if repo.is_dir() else Path("zoo")


def check_root(root: Path | None, must_exist: bool = False) -> Path:
    """The zoo folder a command was given, checked before any work: never a file; `must_exist`
    for commands that only read it."""
    root = Path(root or default_root())
    if root.exists() and not root.is_dir():
        raise GenbotError(f"--zoo {root}: is a file; expected a zoo folder")
    if must_exist and not root.is_dir():
        raise GenbotError(f"--zoo {root}: no such folder")
    return root


@dataclass(frozen=True)
class Entry:
    id: str
    folder: Path
    data: dict[str, Any]

    @property
    def kind(self) -> str:
        return self.data["kind"]

    @property
    def weights(self) -> Path:
        return self.folder / {"expert": ACTOR, "student": URMA_FILE, "unfinished": STATE_FILE}[self.kind]


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def expert_id(robot: str) -> str:
    return f"expert/{RobotId.parse(robot)}"


def unfinished_id(robot: str) -> str:
    return f"unfinished/{RobotId.parse(robot)}"


def has(entry_id: str, root: Path | None = None) -> bool:
    """Whether the zoo holds the entry `entry_id`."""
    return (Path(root or default_root()) / entry_id / ENTRY).is_file()


def _train_seconds(metrics: dict[str, Any], progress: list[dict[str, Any]]) -> float:
    """A run's training seconds: what a restore carried over plus collect + update of its progress rows."""
    return metrics.get("train_seconds_restored", 0.0) + sum(r.get("/perf/collect_s", 0.0) + r.get("/perf/update_s", 0.0) for r in progress)


def _read_entry(folder: Path, entry_id: str) -> Entry:
    data = read_json(folder / ENTRY, "zoo entry")
    if not isinstance(data, dict) or data.get("kind") not in KINDS or not isinstance(data.get("files"), dict):
        raise GenbotError(f"zoo entry {folder / ENTRY}: not a GenBot zoo entry (needs kind {'|'.join(KINDS)} and files)")
    return Entry(entry_id, folder, data)


def lineage(data: dict) -> tuple:
    """(preset, seed) of an expert or unfinished entry's data: runs of one lineage continue each other."""
    return data.get("preset"), data.get("seed")


def hidden(path: Path) -> bool:
    """Whether `path` lies in a dot folder: what `atomic_dir` leaves of a write or a swap that a
    kill interrupted (`.NAME.*.tmp`, `.NAME.old`), never an entry."""
    return any(part.startswith(".") for part in path.parts)


def entries(root: Path | None = None) -> list[Entry]:
    root = Path(root or default_root())
    found = sorted(p.parent for p in root.glob(f"*/**/{ENTRY}") if not hidden(p.relative_to(root))) if root.is_dir() else []
    return [_read_entry(folder, folder.relative_to(root).as_posix()) for folder in found]


def get(entry_id: str, root: Path | None = None) -> Entry:
    root = Path(root or default_root())
    entry_id = entry_id.removeprefix(PREFIX).strip("/")
    folder = root / entry_id
    if not entry_id or ".." in Path(entry_id).parts or not (folder / ENTRY).is_file():
        known = ", ".join(e.id for e in entries(root)[:6]) if root.is_dir() else ""
        raise GenbotError(f"zoo id {entry_id!r}: no such entry in {root}" + (f" (e.g. {known})" if known else " (the zoo is empty)"))
    return _read_entry(folder, entry_id)


def check_files(entry: Entry) -> None:
    """Every file of the entry is there with the size and sha256 its manifest records."""
    for name, want in entry.data["files"].items():
        path = entry.folder / name
        if not path.is_file():
            raise GenbotError(f"zoo entry {entry.id}: file {name} is missing")
        if path.stat().st_size != want["bytes"] or sha256(path) != want["sha256"]:
            raise GenbotError(f"zoo entry {entry.id}: {name} does not match its recorded sha256 (corrupted or replaced)")


def resolve(spec: str | Path, root: Path | None = None) -> Path:
    """`zoo:ID` -> the entry's weights file, after checking its hash; anything else -> a path."""
    text = str(spec)
    if not text.startswith(PREFIX):
        return Path(text)
    entry = get(text, root)
    check_files(entry)
    return entry.weights


def load_policy(spec: str | Path, device: str = "cpu", root: Path | None = None):
    """A zoo id, expert checkpoint/run folder/actor file or URMA checkpoint/run folder/file, as a Policy."""
    from genbot.policy.student import load_policy as load_path

    return load_path(resolve(spec, root), device)


def _file_record(path: Path) -> dict[str, Any]:
    return {"sha256": sha256(path), "bytes": path.stat().st_size}


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def preset_of(expert_cfg: dict[str, Any]) -> str:
    """The preset a run's expert config was made from: as recorded, else (runs from before the
    config recorded it) the preset equal to it on every field but the per-run ones."""
    if expert_cfg.get("preset") not in (None, "custom"):
        return expert_cfg["preset"]
    per_run = {"preset", "seed", "save_interval", "iterations", "num_envs"}
    for name, preset in PRESETS.items():
        base = {k: v for k, v in preset.to_dict().items() if k not in per_run}
        if all(_jsonish(expert_cfg.get(k)) == _jsonish(v) for k, v in base.items()):
            return name
    return "custom"


def _jsonish(value: Any) -> Any:
    return [_jsonish(v) for v in value] if isinstance(value, (list, tuple)) else value


def evaluation_record(result, protocol: EvalProtocol) -> dict[str, Any]:
    """An `Evaluation` as a zoo entry stores it, with the protocol that produced it."""
    s = result.summary()
    return {
        "protocol": protocol.record(),
        "mean_return": s["mean_return"], "stderr": s["std_return"] / max(1, protocol.num_envs) ** 0.5, "std_return": s["std_return"],
        "fall_fraction": s["fall_fraction"], "mean_length": s["mean_length"], "xy_tracking_error": s["xy_tracking_error"],
        "pair_airborne": s["pair_airborne"],
    }


def _target(root: Path, entry_id: str, dtype: str, replace: bool):
    """The entry's folder and storage dtype, checked before any work is done."""
    import torch

    folder = root / entry_id
    if (folder / ENTRY).exists() and not replace:
        raise GenbotError(f"zoo entry {entry_id}: exists already in {root} (pass --replace to overwrite it)")
    dtypes = {"float16": torch.float16, "float32": torch.float32}
    if dtype not in dtypes:
        raise GenbotError(f"--dtype {dtype}: expected one of {', '.join(dtypes)}")
    return folder, dtypes[dtype]


def add_expert(run: Path, root: Path | None = None, dtype: str = "float16", envs: int = EvalProtocol.num_envs, seed: int = EvalProtocol.seed,
               replace: bool = False, training_state: bool = False) -> Entry:
    """Store a finished expert run: its actor as safetensors, evaluated from the stored file; with
    `training_state`, also its full PPO state (`training_state.STATE_FILE`, about 5 MB), so that
    `restore_run` can continue its training on another machine."""

    from genbot.experts.evaluate import evaluate
    from genbot.experts.policy import ExpertPolicy, export_actor
    from genbot.experts.train import LATEST, load_checkpoint, training_complete
    from genbot.generate.importer import import_robot
    from genbot.zoo import training_state as training_state_file

    root = Path(root or default_root())
    run = Path(run)
    if not training_complete(run):
        raise GenbotError(f"run {run}: not a finished expert run (needs metrics.json and latest.pt)")
    config = read_json(run / "config.json", "run config")
    metrics = read_json(run / "metrics.json", "run metrics")
    robot = str(RobotId.parse(config["robot"]))  # one spelling in every manifest, however the run was named
    entry_id = expert_id(robot)
    folder, torch_dtype = _target(root, entry_id, dtype, replace)
    progress = read_jsonl(run / "progress.jsonl")
    with atomic_dir(folder) as tmp:
        meta = export_actor(run, tmp / ACTOR, torch_dtype)
        protocol = EvalProtocol(num_envs=envs, seed=seed)
        result = evaluate(ExpertPolicy(tmp / ACTOR), import_robot(robot), robot, num_envs=protocol.num_envs, seed=protocol.seed,
                          max_steps=protocol.max_steps)
        data = {
            "id": entry_id, "kind": "expert", "robot": robot, "robot_class": config.get("robot_class"),
            "preset": preset_of(config["expert"]), "seed": config["expert"].get("seed"),
            "iterations": metrics["iterations"], "env_steps": metrics["env_steps"],
            "wall_seconds": metrics["wall_seconds"],
            "train_seconds": _train_seconds(metrics, progress),
            "machine": config.get("machine") or _this_machine(),
            "evaluation": evaluation_record(result, protocol),
            "final_train_return": metrics.get("final_train_return"), "final_curriculum": metrics.get("final_curriculum"),
            "config": config, "commit": config.get("commit") or project_commit(), "dtype": meta["dtype"],
            "files": {ACTOR: _file_record(tmp / ACTOR)}, "added": _now(),
        }
        if training_state:
            training_state_file.save(load_checkpoint(run / LATEST), tmp / STATE_FILE)
            data["files"][STATE_FILE] = _file_record(tmp / STATE_FILE)
        atomic_write_json(tmp / ENTRY, data)
    return _read_entry(folder, entry_id)


def restore_run(entry_id: str, run: Path, root: Path | None = None) -> bool:
    """Rebuild an expert's run folder from a zoo entry's training state (a below-gate expert's or an
    unfinished run's: checkpoint, config, metrics), so that `train-expert --resume` continues it;
    False if the entry keeps no training state. The earlier iterations' progress rows are not kept:
    their training seconds are."""
    from genbot.experts.train import LATEST
    from genbot.zoo import training_state as training_state_file

    entry = get(entry_id, root)
    if STATE_FILE not in entry.data["files"]:
        return False
    check_files(entry)
    state = training_state_file.load(entry.folder / STATE_FILE)
    run.mkdir(parents=True, exist_ok=True)
    atomic_torch_save(run / LATEST, state)
    atomic_write_json(run / "config.json", entry.data["config"])
    atomic_write_json(run / "metrics.json", {
        "robot": entry.data["robot"], "iterations": entry.data["iterations"], "env_steps": entry.data["env_steps"],
        "wall_seconds": entry.data["wall_seconds"], "train_seconds_restored": entry.data["train_seconds"],
        "restored_from": entry.id,
    })
    return True


def add_unfinished(run: Path, root: Path | None = None) -> Entry:
    """Store an expert run that stopped before its last iteration (a stopped session, a killed
    job): its full PPO state and config, no evaluation, as `unfinished/<class>/<index>`. A study on
    any machine continues it (`restore_run`) instead of training the robot again, and drops it when
    the expert's own entry is added. A below-gate expert's own training state is dropped once a run
    of the same preset and seed (its second chance) is further along: the study continues from the
    furthest state only, and two 5 MB states per robot would crowd the zoo's budget; `superseded`
    in the returned entry's data names it. An unfinished entry of the same preset and seed that is
    further along is never replaced (another machine's run went further). An interrupted run
    records no wall time, so its training seconds (collect + update of every iteration) stand for it."""
    from genbot.experts.train import LATEST, load_checkpoint, training_complete
    from genbot.zoo import training_state as training_state_file

    root, run = Path(root or default_root()), Path(run)
    if not (run / LATEST).is_file():
        raise GenbotError(f"run {run}: holds no checkpoint ({LATEST}) to keep")
    config = read_json(run / "config.json", "run config")
    if training_complete(run, int(config["iterations"])):
        raise GenbotError(f"run {run}: finished all {config['iterations']} iterations; store it with genbot zoo add-expert")
    robot = str(RobotId.parse(config["robot"]))
    entry_id = unfinished_id(robot)
    state = load_checkpoint(run / LATEST)
    done = int(state["iter"]) + 1
    progress = [r for r in read_jsonl(run / "progress.jsonl") if r["iteration"] < done]
    earlier = read_json(run / "metrics.json", "run metrics") if (run / "metrics.json").is_file() else {}
    seconds = _train_seconds(earlier, progress)
    preset, seed = preset_of(config["expert"]), config["expert"].get("seed")
    kept = get(entry_id, root) if has(entry_id, root) else None
    if kept is not None and lineage(kept.data) == (preset, seed) and kept.data["iterations"] > done:
        raise GenbotError(f"run {run}: the zoo's {entry_id} of the same preset and seed is further along "
                          f"({kept.data['iterations']} iterations, this run {done}); not replaced")
    with atomic_dir(root / entry_id) as tmp:
        training_state_file.save(state, tmp / STATE_FILE)
        data = {
            "id": entry_id, "kind": "unfinished", "robot": robot, "robot_class": config.get("robot_class"),
            "preset": preset, "seed": seed, "iterations": done,
            "target_iterations": int(config["iterations"]),
            "env_steps": done * config["expert"]["num_envs"] * config["expert"]["num_steps_per_env"],
            "wall_seconds": seconds, "train_seconds": seconds, "machine": config.get("machine") or _this_machine(),
            "config": config, "commit": config.get("commit") or project_commit(),
            "files": {STATE_FILE: _file_record(tmp / STATE_FILE)}, "added": _now(),
        }
        atomic_write_json(tmp / ENTRY, data)
    entry = _read_entry(root / entry_id, entry_id)
    expert = get(expert_id(robot), root) if has(expert_id(robot), root) else None
    if (expert is not None and STATE_FILE in expert.data["files"] and expert.data["iterations"] < done
            and lineage(expert.data) == lineage(entry.data)):
        drop_file(expert.id, STATE_FILE, root)
        entry.data["superseded"] = f"{expert.id}/{STATE_FILE}"
    return entry


def remove(entry_id: str, root: Path | None = None) -> bool:
    """Delete an entry's folder (an unfinished run once its expert is in the zoo); False if absent."""
    import shutil

    root = Path(root or default_root())
    if not has(entry_id, root):
        return False
    shutil.rmtree(root / entry_id)
    return True


def drop_file(entry_id: str, name: str, root: Path | None = None) -> Entry:
    """The entry without its file `name`, if it has one: an expert that passed the gate trains no
    further (STATE_FILE), nor does one whose later run keeps a further state, and a study's student
    that is not deployed needs no ONNX (ONNX_FILE, two thirds of a student's bytes)."""
    entry = get(entry_id, root)
    if name in entry.data["files"]:
        data = {**entry.data, "files": {k: v for k, v in entry.data["files"].items() if k != name}}
        atomic_write_json(entry.folder / ENTRY, data)
        (entry.folder / name).unlink()
    return get(entry_id, root)


def _this_machine() -> str:
    return machine_line() + " (recorded when the entry was added)"


def add_student(run: Path, name: str, root: Path | None = None, dtype: str = "float16", evaluation: dict[str, Any] | None = None,
                replace: bool = False, notes: dict[str, Any] | None = None, onnx: bool = True) -> Entry:
    """Store a distilled student: safetensors, an ONNX file with dynamic joints (unless `onnx` is
    False: a study's intermediate students keep the zoo small), its manifest entry. `name` may
    have one folder level (`cpu-quadruped/n03-s1`)."""

    from genbot.policy.export import export_onnx
    from genbot.policy.student import URMAPolicy, export_urma, read_checkpoint

    root = Path(root or default_root())
    run = Path(run)
    best = run / BEST_CHECKPOINT if run.is_dir() else run
    if not best.is_file():
        raise GenbotError(f"student {run}: no {BEST_CHECKPOINT} (expected a finished distillation folder)")
    parts = name.split("/")
    if not name or len(parts) > 2 or any(not p or p.startswith(".") for p in parts):
        raise GenbotError(f"student name {name!r}: expected a plain folder name, e.g. quadruped-24 or cpu-quadruped/n24-s0")
    entry_id = f"student/{name}"
    folder, torch_dtype = _target(root, entry_id, dtype, replace)
    metrics = read_json(run / "metrics.json", "distillation metrics") if (run / "metrics.json").is_file() else {}
    with atomic_dir(folder) as tmp:
        meta = export_urma(best, tmp / URMA_FILE, torch_dtype)
        if onnx:
            export_onnx(URMAPolicy(tmp / URMA_FILE).model, tmp / ONNX_FILE)
        data = {
            "id": entry_id, "kind": "student", "robots": meta["robots"], "model_config": meta["model_config"],
            "epoch": meta["epoch"], "val_loss": meta["val_loss"], "config": json.loads(json.dumps(read_checkpoint(best).get("config"))),
            "distill": {k: v for k, v in metrics.items() if k != "history"},
            "evaluation": evaluation or {}, "machine": _this_machine(), "commit": project_commit(), "dtype": meta["dtype"],
            "files": {f: _file_record(tmp / f) for f in (URMA_FILE, ONNX_FILE) if (tmp / f).is_file()}, "added": _now(),
            **(notes or {}),
        }
        atomic_write_json(tmp / ENTRY, data)
    return _read_entry(folder, entry_id)


def verify(root: Path | None = None) -> list[tuple[str, str]]:
    """(id, problem or 'ok') for every entry: hashes, that it loads, that it fits its robots' layout."""
    from genbot.zoo import training_state as training_state_file

    out = []
    for entry in entries(root):
        try:
            check_files(entry)
            if entry.kind == "unfinished":  # a training state: it loads, for a robot this project knows
                training_state_file.load(entry.weights)
                RobotId.parse(entry.data["robot"])
            else:
                _check_layout(entry)
            out.append((entry.id, "ok"))
        except GenbotError as e:
            out.append((entry.id, str(e)))
    return out


def _check_layout(entry: Entry) -> None:
    """Load the weights and act once on each robot the entry is for, in a one-env copy of its MDP."""
    from genbot.envs import EnvConfig, LocomotionEnv
    from genbot.experts.policy import ExpertPolicy
    from genbot.generate.importer import import_robot
    from genbot.policy.student import URMAPolicy

    robots = [entry.data["robot"]] if entry.kind == "expert" else list(entry.data["robots"])
    policy = ExpertPolicy(entry.weights) if entry.kind == "expert" else URMAPolicy(entry.weights)
    for robot in robots:
        env = LocomotionEnv(import_robot(robot), EnvConfig(num_envs=1))
        if entry.kind == "expert":
            want = env.get_observations()["actor"].shape[1]
            if policy.num_obs != want or policy.num_joints != env.num_actions:
                raise GenbotError(f"zoo entry {entry.id}: actor takes {policy.num_obs} observations and gives {policy.num_joints} "
                                  f"actions; {robot} has {want} and {env.num_actions}")
        action = policy.act(env)
        if tuple(action.shape) != (1, env.num_actions):
            raise GenbotError(f"zoo entry {entry.id}: gave actions of shape {tuple(action.shape)} on {robot}")
