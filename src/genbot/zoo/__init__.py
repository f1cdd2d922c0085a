"""The model zoo: trained experts and students kept in the repository, so they work after `git clone`.

Layout (one folder per entry; adding an expert is one commit of its folder):

    zoo/expert/<class>/<index:04d>/actor.safetensors + entry.json (+ state.safetensors while a
        below-gate expert's training may still go on: `training_state`)
    zoo/student/<name>/urma.safetensors + entry.json (+ urma.onnx for the deployed student)
    zoo/unfinished/<class>/<index:04d>/state.safetensors + entry.json (an expert run stopped before
        its last iteration, continued by the next study on any machine, then removed)

An entry's id is its folder relative to the zoo (`expert/quadruped/0011`); commands take it as
`zoo:expert/quadruped/0011`. `entry.json` is the manifest entry: what was trained (robot, preset,
seed, iterations, env steps, wall time, machine, the full run config, project commit), how it
scores under the paper's protocol, and each file's sha256, checked on every load.
"""

from genbot.zoo.store import (
    PREFIX,
    Entry,
    add_expert,
    add_student,
    check_root,
    default_root,
    entries,
    get,
    load_policy,
    resolve,
    verify,
)

__all__ = ["PREFIX", "Entry", "add_expert", "add_student", "check_root", "default_root", "entries", "get", "load_policy", "resolve", "verify"]
