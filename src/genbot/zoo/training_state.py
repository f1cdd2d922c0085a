"""A full PPO state (actor, critic, normalisers, optimiser moments, curriculum) as a zoo file
(`store.STATE_FILE`): a below-gate expert's, so that its second chance continues it on any machine
instead of training it again from scratch (1,000 iterations, about 42 minutes on 2 cores), and an
unfinished run's, so that a stopped session's expert goes on in the next one.

The checkpoint is a nested dict of tensors and plain values. It is stored as safetensors (no
pickle, so a stored file cannot run code when loaded): the tensors under their '/'-joined paths,
and the rest of the tree as JSON in the file's metadata, each tensor replaced by its path.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from genbot.errors import GenbotError

_TREE = "genbot_training_state"
_TENSOR = "__tensor__"


def _flatten(value: Any, path: str, tensors: dict[str, torch.Tensor]) -> Any:
    if torch.is_tensor(value):
        tensors[path] = value.detach().cpu().contiguous()
        return {_TENSOR: path}
    if isinstance(value, dict):
        return {"dict": [[k, _flatten(v, f"{path}/{k}", tensors)] for k, v in value.items()]}
    if isinstance(value, (list, tuple)):
        return {"tuple" if isinstance(value, tuple) else "list": [_flatten(v, f"{path}/{i}", tensors) for i, v in enumerate(value)]}
    if value is None or isinstance(value, (bool, int, float, str)):
        return {"value": value}
    raise GenbotError(f"training state {path}: cannot store a {type(value).__name__}")


def _unflatten(node: dict[str, Any], tensors: dict[str, torch.Tensor]) -> Any:
    if _TENSOR in node:
        return tensors[node[_TENSOR]]
    if "dict" in node:
        return {k: _unflatten(v, tensors) for k, v in node["dict"]}
    if "list" in node:
        return [_unflatten(v, tensors) for v in node["list"]]
    if "tuple" in node:
        return tuple(_unflatten(v, tensors) for v in node["tuple"])
    return node["value"]


def save(state: dict[str, Any], path: Path) -> None:
    """Write a training checkpoint's tree as one safetensors file (keys keep their types: an
    optimiser's integer parameter ids stay integers)."""
    from safetensors.torch import save_file

    tensors: dict[str, torch.Tensor] = {}
    tree = _flatten(state, "", tensors)
    save_file(tensors, str(path), metadata={_TREE: json.dumps(tree)})


def load(path: Path) -> dict[str, Any]:
    """The checkpoint tree `save` wrote; one error line for a file that is not one."""
    from safetensors import safe_open

    try:
        with safe_open(str(path), framework="pt") as f:
            tree = json.loads((f.metadata() or {})[_TREE])
            tensors = {k: f.get_tensor(k) for k in f.keys()}
        return _unflatten(tree, tensors)
    except Exception as e:  # truncated, foreign or hand-edited: never a half-loaded state
        raise GenbotError(f"{path}: not a GenBot training state ({str(e).splitlines()[0][:120]})") from None
