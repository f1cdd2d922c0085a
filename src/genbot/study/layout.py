"""Where a study keeps its work: one tree for both kinds of study (`runner.run_study`'s curves and
`campaign.run_campaign`'s count curve, which the main job runs too), so every stage of either finds
the others' files and resumes from them.

    experts/<class>/<index>/   expert run folders (RobotId.folder, as experts.fanout.run_experts writes them)
    demos/<class>_<index>.h5   demonstrations, regenerated rather than stored
    students/<name>/           distillation folders (best.pt, latest.pt, metrics.json)
    evals/<name>[/<robot>].json evaluation records, one file each, so a killed stage resumes
    tasks.jsonl                where each task ran: stage, status, seconds, host and process
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from genbot.generate.variants import RobotId, is_id


def slug(name: str) -> str:
    """A student name (`all@0.5`) or a robot id (`quadruped/0008`, RobotId.slug) as one path component."""
    return RobotId.parse(name).slug if is_id(name) else name.replace("/", "_").replace("@", "_")


@dataclass(frozen=True)
class StudyLayout:
    root: Path

    @property
    def experts(self) -> Path:
        return self.root / "experts"

    def expert(self, robot_id: str) -> Path:
        return RobotId.parse(robot_id).folder(self.experts)

    def demo(self, robot_id: str) -> Path:
        return self.root / "demos" / f"{slug(robot_id)}.h5"

    def student(self, name: str) -> Path:
        return self.root / "students" / slug(name)

    def evaluation(self, name: str, robot_id: str | None = None) -> Path:
        """One evaluation record: a student's on one robot (`evals/<name>/<robot>.json`), or a whole
        evaluation job's (`evals/<name>.json`)."""
        if robot_id is None:
            return self.root / "evals" / f"{slug(name)}.json"
        return self.root / "evals" / slug(name) / f"{slug(robot_id)}.json"

    def task_log(self, stage: str) -> Callable[[dict[str, Any]], None]:
        """An `on_done` for `tasks.run_tasks` that appends each finished task's row to `tasks.jsonl`
        (tracebacks left out): on a cluster, the record of which node ran what and for how long."""

        def record(row: dict[str, Any]) -> None:
            self.root.mkdir(parents=True, exist_ok=True)
            with open(self.root / "tasks.jsonl", "a") as f:
                f.write(json.dumps({"stage": stage, **{k: v for k, v in row.items() if k != "traceback"}}, default=str) + "\n")

        return record
