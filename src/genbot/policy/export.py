"""Export URMA to one ONNX file that takes any robot: dynamic batch and joint axes.

Inputs: `joint_descriptors` [B, J, 18], `joint_obs` [B, J, 3], `general_obs` [B, 20] (the 9
varying numbers then the 11 robot constants) and `joint_mask` [B, J] (bool). Output `actions`
[B, J], raw (multiply by the action scale and add the nominal pose for joint targets). The
observation layout, normalisations and versions are stored as ONNX metadata.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import torch
from torch import nn

import genbot
from genbot import spec
from genbot.errors import GenbotError
from genbot.io import atomic_write_bytes
from genbot.policy.urma import URMA

INPUTS = ("joint_descriptors", "joint_obs", "general_obs", "joint_mask")
OPSET = 18


class _Exported(nn.Module):
    def __init__(self, model: URMA) -> None:
        super().__init__()
        self.model = model

    def forward(self, d, joint_obs, general_obs, mask):
        return self.model(d, joint_obs, general_obs, mask)


def metadata() -> dict[str, str]:
    return {"genbot_version": genbot.__version__, "observation_layout": json.dumps(spec.layout()), "opset": str(OPSET)}


def export_onnx(model: URMA, path: Path) -> Path:
    """Write the ONNX file atomically and check it.

    Uses the TorchScript exporter (`dynamo=False`, as mjlab does): on this model it took 5.6 s
    against 103 s for the torch.export-based one, with the same outputs (both within 7e-7).
    """
    import warnings

    import onnx

    model = model.eval()
    b, j = 2, 12  # example sizes: the batch and joint axes are dynamic
    args = (torch.zeros(b, j, spec.DESCRIPTOR_DIM), torch.zeros(b, j, spec.JOINT_OBS_DIM), torch.zeros(b, spec.GENERAL_DIM),
            torch.ones(b, j, dtype=torch.bool))
    per_joint = {0: "batch", 1: "joints"}
    axes = {"joint_descriptors": per_joint, "joint_obs": per_joint, "general_obs": {0: "batch"}, "joint_mask": per_joint, "actions": per_joint}
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        # The trace's one shape test, `URMA._encode_groups` choosing the folded first core layer, sees the
        # example's one-row-per-robot groups and records the plain product, right for any shape.
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(_Exported(model), args, buffer, dynamo=False, input_names=list(INPUTS), output_names=["actions"],
                          opset_version=OPSET, dynamic_axes=axes)
    proto = onnx.load_from_string(buffer.getvalue())
    for key, value in metadata().items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(proto)
    atomic_write_bytes(Path(path), proto.SerializeToString())
    return Path(path)


class OnnxPolicyRunner:
    """onnxruntime session over an exported URMA; numpy in, numpy out."""

    def __init__(self, path: Path) -> None:
        import onnxruntime as ort

        path = Path(path)
        if not path.is_file():
            raise GenbotError(f"onnx {path}: " + ("is a folder, expected an .onnx file" if path.is_dir() else "not found"))
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime raises its own exception types for a truncated or foreign file
            raise GenbotError(f"onnx {path}: not a readable ONNX model ({str(e).splitlines()[0][:160]})") from None
        if [i.name for i in self.session.get_inputs()] != list(INPUTS):
            raise GenbotError(f"onnx {path}: not a GenBot URMA export (inputs {[i.name for i in self.session.get_inputs()]}, expected {list(INPUTS)})")
        self.metadata = self.session.get_modelmeta().custom_metadata_map

    def __call__(self, d: np.ndarray, joint_obs: np.ndarray, general_obs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        if mask is None:
            mask = np.ones(joint_obs.shape[:2], dtype=bool)
        feeds = dict(zip(INPUTS, (d.astype(np.float32), joint_obs.astype(np.float32), general_obs.astype(np.float32), mask)))
        return self.session.run(["actions"], feeds)[0]
