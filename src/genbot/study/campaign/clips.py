"""The report's clips: GIFs of the largest student on its best and worst test robots, the Go2-like
reference and each transfer robot, the last evaluated zero-shot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from genbot.generate.importer import import_robot
from genbot.io import atomic_write_json, read_json
from genbot.study.campaign.evaluation import kept_summary
from genbot.study.layout import slug
from genbot.study.plan import CountPlan
from genbot.zoo import store


CLIP_STEPS = 160  # 3.2 s of control, every 4th step kept: a 40-frame GIF of about half a megabyte


CLIP_COMMAND = (0.5, 0.0, 0.0)  # vx, vy, yaw rate


TRANSFER_SPEED = 0.8
"""The cap on each velocity command for a transfer robot (the paper's for the Go2, Sec. 4.4)."""


def clips(plan: CountPlan, summary: dict[str, Any], entries: dict[str, store.Entry], out: Path,
          transfer_robots: tuple[Path, ...] = (), from_zoo: bool = False) -> list[dict[str, Any]]:
    """GIFs of the largest student (seed 0) on its best and worst test robot, on the Go2-like
    quadruped/8 where it is a test robot and on each transfer robot (a URDF/MJCF it never saw,
    evaluated zero-shot under the protocol with commands capped at TRANSFER_SPEED), each captioned
    with its return; kept when present. A transfer evaluation is kept beside its clip, so
    `--from-zoo` reuses it and never evaluates."""
    from genbot.experts.evaluate import evaluate
    from genbot.experts.play import play
    from genbot.policy.student import URMAPolicy

    if not summary["points"]:
        return []
    largest = summary["points"][-1]["count"]
    name = f"n{largest:02d}-s0"
    if name not in entries:
        return []
    test = entries[name].data["evaluation"]["test"]
    ranked = sorted(test, key=lambda r: test[r]["mean_return"])
    picks = [("best", ranked[-1], test[ranked[-1]]["mean_return"]), ("worst", ranked[0], test[ranked[0]]["mean_return"])]
    reference = f"{plan.robot_class}/0008"
    if reference in test and reference not in (ranked[0], ranked[-1]):
        picks.append(("the Go2-like reference", reference, test[reference]["mean_return"]))
    policy = None
    for file in transfer_robots:
        record = out / "clips" / f"{name}_transfer_{Path(file).stem}.json"
        if not record.is_file():
            if from_zoo:
                continue
            policy = policy or URMAPolicy(entries[name].weights)
            r = evaluate(policy, import_robot(str(file)), Path(file).name, num_envs=plan.eval_envs, seed=plan.seed + 1,
                         max_speed=TRANSFER_SPEED)
            atomic_write_json(record, {"robot": Path(file).name, "max_speed": TRANSFER_SPEED, **kept_summary(r)})
        picks.append((f"transfer, zero-shot (commands capped at {TRANSFER_SPEED:g} m/s)", str(file), read_json(record)["mean_return"]))
    made = []
    for label, robot, mean_return in picks:
        named = Path(robot).stem if label.startswith("transfer") else slug(robot)
        path = out / "clips" / f"{name}_{'transfer_' if label.startswith('transfer') else ''}{named}.gif"
        if not path.is_file():
            policy = policy or URMAPolicy(entries[name].weights)
            path.parent.mkdir(parents=True, exist_ok=True)
            try:
                play(_Commanded(policy, CLIP_COMMAND), import_robot(robot), path, steps=CLIP_STEPS, curriculum=0.0, width=320,
                     height=240, every=4)
            except Exception as e:  # no offscreen GL here: the report is written without its clips, and says why
                return [{"error": f"clips not rendered ({type(e).__name__}: {str(e).splitlines()[0][:160]})"}]
        made.append({"label": label, "robot": Path(robot).name if label.startswith("transfer") else robot, "student": entries[name].id,
                     "mean_return": mean_return, "file": f"clips/{path.name}"})
    for stale in (out / "clips").glob("*"):  # an earlier largest student's clips and records: the report shows this one's
        if not stale.name.startswith(f"{name}_"):
            stale.unlink()
    return made


class _Commanded:
    """A policy run under one fixed velocity command (a clip should show walking, not the MDP's
    random commands)."""

    def __init__(self, policy, command) -> None:
        self.policy, self.command, self.name = policy, command, policy.name

    def act(self, env):
        env.commands[:] = env.commands.new_tensor(self.command)
        return self.policy.act(env)
