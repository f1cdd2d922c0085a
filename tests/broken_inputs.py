"""Broken inputs a hostile or careless user hands the CLI, built in one place (issue 30's fuzz suite).

`make(folder)` writes every one of them into `folder` and returns the marker path a crafted
pickle would create if anything executed it.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

URDF = """<robot name="r">
  <link name="trunk"><inertial><mass value="5"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="leg"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="hip_joint" type="revolute"><parent link="trunk"/><child link="leg"/><axis xyz="0 1 0"/>
    <limit lower="{lower}" upper="{upper}" effort="{effort}" velocity="10"/></joint>
</robot>
"""

PWNED = "pwned"


class _Exploit:
    """Unpickling this runs `open(PWNED, 'w')`: a checkpoint that executes code when loaded unsafely."""

    def __reduce__(self):
        return (eval, (f"open({PWNED!r}, 'w').write('code ran')",))


def make(folder: Path) -> Path:
    import torch

    folder = Path(folder)
    (folder / "afile").write_text("x")
    (folder / "adir").mkdir()
    (folder / "bad.urdf").write_text("<robot name='x'><link")
    (folder / "binary.urdf").write_bytes(bytes(range(256)) * 4)
    (folder / "nan_limits.urdf").write_text(URDF.format(lower="nan", upper="1", effort="10"))
    (folder / "inverted.urdf").write_text(URDF.format(lower="1", upper="-1", effort="10"))
    (folder / "zero_effort.urdf").write_text(URDF.format(lower="-1", upper="1", effort="0"))
    torch.save({"weights": torch.zeros(3), "payload": _Exploit()}, folder / "pickle.pt")
    torch.save({"actor_state_dict": {"w": torch.zeros(64, 64)}, "iter": 3}, folder / "whole.pt")
    data = (folder / "whole.pt").read_bytes()
    (folder / "truncated.pt").write_bytes(data[: len(data) // 2])
    (folder / "binary.pt").write_bytes(np.random.default_rng(0).bytes(4096))
    (folder / "truncated.onnx").write_bytes(b"\x08\x07\x12\x04genbot")
    with h5py.File(folder / "foreign.h5", "w") as f:
        f.create_dataset("images", data=np.zeros((4, 8, 8)))
    (folder / "h5dir").mkdir()
    with h5py.File(folder / "h5dir" / "foreign.h5", "w") as f:
        f.attrs["robot"] = "quadruped/0008"
        f.create_dataset("images", data=np.zeros((4, 8, 8)))
    raw = (folder / "foreign.h5").read_bytes()
    (folder / "truncated.h5").write_bytes(raw[: len(raw) // 3])
    (folder / "binary.h5").write_bytes(np.random.default_rng(1).bytes(2048))
    (folder / "plan_list.json").write_text(json.dumps([1, 2]))
    (folder / "gpu_list.json").write_text(json.dumps({"stages": []}))
    (folder / "gpu_rate.json").write_text(json.dumps({"stages": {"expert": {"env_steps_per_second": "fast"}}}))
    return folder / PWNED
