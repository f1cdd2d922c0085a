"""Write GenBot-1K to disk: `OUT/<class>/<index:04d>/{robot.xml, robot.urdf, robot.json}` + `index.json`.

Each robot folder appears atomically; `index.json` is written last, so its presence means the
dataset is complete. A rerun skips robots already written by the same generator (same source
fingerprint), so an interrupted generation resumes where it stopped.
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, Callable, Iterable

import mujoco

from genbot.errors import GenbotError
from genbot.generate import splits
from genbot.generate.robot import SCHEMA_VERSION, build_robot, hold_nominal
from genbot.generate.tables import CLASSES
from genbot.generate.variants import RobotId, Variant, all_variants, enumerate_class, parse_id
from genbot.host import die_with_parent
from genbot.io import atomic_dir, atomic_write_json, output_dir, read_json

INDEX_FILE = "index.json"
REPORT_FILE = "generation_report.json"


@cache
def generator_fingerprint() -> str:
    """Hash of the generator's own source: robots written by other code are rebuilt, not reused."""
    digest = hashlib.sha256(str(SCHEMA_VERSION).encode())
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def urdf_joint_count(urdf: str) -> int:
    """Hinge joints MuJoCo's own URDF compiler finds in the file (it must compile)."""
    model = mujoco.MjModel.from_xml_string(urdf)
    return int((model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE).sum())


def _row(meta: dict[str, Any]) -> dict[str, Any]:
    return {
        "id": meta["id"], "class": meta["class"], "index": meta["index"], "num_joints": meta["num_joints"],
        "knees_per_leg": meta["knees_per_leg"], "split": meta["split"], **meta["checks"],
    }


def _existing(folder: Path) -> dict[str, Any] | None:
    meta_path = folder / "robot.json"
    if not (meta_path.is_file() and (folder / "robot.xml").is_file() and (folder / "robot.urdf").is_file()):
        return None
    try:
        meta = read_json(meta_path)
    except GenbotError:
        return None
    return meta if meta.get("generator") == generator_fingerprint() else None


def generate_robot(out: Path, variant: Variant) -> dict[str, Any]:
    """Build, check and write one robot (or reuse it); returns its index row with check results."""
    folder = variant.robot_id.folder(out)
    meta = _existing(folder)
    if meta is not None:
        return _row(meta)
    robot = build_robot(variant)
    urdf = robot.urdf()
    hold = hold_nominal(robot)
    meta = robot.metadata()
    meta["split"] = splits.split_of(variant.robot_class, variant.index)
    meta["generator"] = generator_fingerprint()
    meta["checks"] = {
        "urdf_joints": urdf_joint_count(urdf),
        "hold_finite": hold.finite,
        "hold_final_height": hold.final_height,
        "sagged": hold.sagged,
    }
    if meta["checks"]["urdf_joints"] != meta["num_joints"]:
        raise RuntimeError(f"{variant.id}: URDF has {meta['checks']['urdf_joints']} joints, MJCF {meta['num_joints']}")
    with atomic_dir(folder) as tmp:
        (tmp / "robot.xml").write_text(robot.spec.to_xml())
        (tmp / "robot.urdf").write_text(urdf)
        atomic_write_json(tmp / "robot.json", meta)
    return _row(meta)


def _generate_one(args: tuple[str, str, int]) -> dict[str, Any]:
    out, robot_class, index = args
    return generate_robot(Path(out), enumerate_class(robot_class)[index])


@dataclass
class GenerationReport:
    rows: list[dict[str, Any]]

    def per_class(self) -> dict[str, dict[str, int]]:
        out: dict[str, dict[str, int]] = {}
        for c in CLASSES:
            rows = [r for r in self.rows if r["class"] == c]
            if rows:
                out[c] = {
                    "robots": len(rows),
                    "test": sum(r["split"] == "test" for r in rows),
                    "sagged": sum(r["sagged"] for r in rows),
                    "non_finite": sum(not r["hold_finite"] for r in rows),
                }
        return out

    def joint_counts(self) -> dict[str, dict[int, int]]:
        return {c: dict(sorted(Counter(r["num_joints"] for r in self.rows if r["class"] == c).items())) for c in CLASSES}


def select_variants(classes: Iterable[str] | None = None, ids: Iterable[str] | None = None) -> list[Variant]:
    if ids:
        return [parse_id(i) for i in ids]
    wanted = set(classes or CLASSES)
    unknown = wanted - set(CLASSES)
    if unknown:
        raise GenbotError(f"--classes {','.join(sorted(unknown))}: expected any of {', '.join(CLASSES)}")
    return [v for v in all_variants() if v.robot_class in wanted]


def generate(
    out: Path,
    variants: list[Variant] | None = None,
    jobs: int | None = None,
    on_progress: Callable[[dict[str, Any]], None] | None = None,
) -> GenerationReport:
    """Generate `variants` (default: all 1,012) into `out` with `jobs` worker processes."""
    output_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    variants = all_variants() if variants is None else variants
    jobs = max(1, jobs or os.cpu_count() or 1)
    args = [(str(out), v.robot_class, v.index) for v in variants]
    rows: list[dict[str, Any]] = []
    # spawn, not fork: forking a process with live threads (torch, Ray) can deadlock the child.
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(jobs, mp_context=spawn, initializer=die_with_parent) if jobs > 1 else nullcontext() as pool:
        for row in pool.map(_generate_one, args, chunksize=8) if pool else map(_generate_one, args):
            rows.append(row)
            if on_progress is not None:
                on_progress(row)
    report = GenerationReport(rows)
    write_index(out, report)
    return report


def write_index(out: Path, report: GenerationReport) -> None:
    """Index every robot present under `out` (this run's and earlier ones'), then the report."""
    present = {}
    for c in CLASSES:
        for folder in sorted((out / c).glob("[0-9][0-9][0-9][0-9]")) if (out / c).is_dir() else ():
            meta = _existing(folder)
            if meta is not None:
                present[meta["id"]] = _row(meta)
    for row in report.rows:
        present[row["id"]] = row
    rows = [present[k] for k in sorted(present, key=lambda i: (CLASSES.index(i.split("/")[0]), i))]
    index = {
        "schema_version": SCHEMA_VERSION,
        "generator": generator_fingerprint(),
        "robots": [{k: r[k] for k in ("id", "class", "index", "num_joints", "knees_per_leg", "split")} for r in rows],
    }
    atomic_write_json(out / REPORT_FILE, {"per_class": GenerationReport(rows).per_class(), "robots": rows})
    atomic_write_json(out / INDEX_FILE, index)


def load_index(out: Path) -> dict[str, Any]:
    if out.exists() and not out.is_dir():
        raise GenbotError(f"dataset folder {out}: is a file; expected the folder `genbot generate` wrote")
    if not out.is_dir():
        raise GenbotError(f"dataset folder {out}: not found (run `genbot generate {out}` first)")
    index = read_json(out / INDEX_FILE, "dataset index")
    if not isinstance(index, dict) or "robots" not in index:
        raise GenbotError(f"dataset index {out / INDEX_FILE}: not a GenBot index (no 'robots' list)")
    return index


def load_robot_meta(out: Path, robot_id: str) -> dict[str, Any]:
    return read_json(RobotId.parse(robot_id).folder(out) / "robot.json", "robot metadata")
