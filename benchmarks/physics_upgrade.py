"""Benchmark: the env's physics under two MuJoCo installs, in one run (old against new).

Runs `benchmarks/env_step.py` (512 envs by default, floor pairs, 4 substeps per control step,
the env's own scene model) under each interpreter in alternating rounds, so a noisy machine slows
both alike, and prints each robot's median raw physics and env control steps/s with the new/old
ratio. The project code is the same for both; only the mujoco packages differ.
Run: .venv/bin/python benchmarks/physics_upgrade.py --old /tmp/venv401/bin/python [--rounds 2]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run(python: str, envs: int, seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        subprocess.run([python, str(HERE / "env_step.py"), "--envs", str(envs), "--rounds", "1", "--seconds", str(seconds),
                        "--json", str(out)], check=True, capture_output=True, text=True)
        return json.loads(out.read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", required=True, help="python of the install to compare against")
    parser.add_argument("--new", default=sys.executable)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--envs", type=int, default=512)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--json", help="write the raw figures here")
    args = parser.parse_args()
    rounds: dict[str, list[dict]] = {"old": [], "new": []}
    for _ in range(args.rounds):
        for name in ("old", "new"):
            rounds[name].append(run(getattr(args, name), args.envs, args.seconds))
    versions = {k: v[0]["mujoco"] for k, v in rounds.items()}
    print(f"mujoco old {versions['old']}, new {versions['new']}; {args.envs} envs, {args.rounds} alternating rounds, medians")
    print(f"{'robot':14s} {'raw old':>9s} {'raw new':>9s} {'new/old':>8s} {'env old':>9s} {'env new':>9s} {'new/old':>8s}")
    table = []
    for i, r in enumerate(rounds["new"][0]["results"]):
        med = {k: {f: statistics.median(x["results"][i][f] for x in rounds[k]) for f in ("raw", "env")} for k in rounds}
        print(f"{r['robot']:14s} {med['old']['raw']:9.0f} {med['new']['raw']:9.0f} {med['new']['raw'] / med['old']['raw']:8.2f} "
              f"{med['old']['env']:9.0f} {med['new']['env']:9.0f} {med['new']['env'] / med['old']['env']:8.2f}")
        table.append({"robot": r["robot"], **{f"{k}_{f}": med[k][f] for k in med for f in med[k]}})
    if args.json:
        Path(args.json).write_text(json.dumps({"versions": versions, "envs": args.envs, "rows": table, "rounds": rounds}, indent=1) + "\n")


if __name__ == "__main__":
    main()
