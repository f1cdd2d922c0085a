"""Atomic file and folder writes: a reader sees the old content or the new, never half of it."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from genbot.errors import GenbotError


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; outputs are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_torch_save(path: Path, obj: Any) -> None:
    """torch.save, atomically (checkpoints must never be left half-written by a kill)."""
    import io

    import torch

    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def finite_json(obj: Any) -> Any:
    """`obj` with every NaN or infinity as null: JSON has no such numbers, and Python's `NaN`
    literal makes a file other tools cannot parse."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    return obj


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(finite_json(obj), indent=1, allow_nan=False) + "\n")


@contextmanager
def atomic_dir(path: Path) -> Iterator[Path]:
    """Yield a temporary sibling folder; on success it replaces `path` whole, on error it vanishes."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    os.chmod(tmp, 0o755)  # mkdtemp creates 0700; outputs are ordinary folders
    try:
        yield tmp
        if path.exists():
            old = path.with_name(f".{path.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            path.rename(old)
            tmp.rename(path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            tmp.rename(path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def output_dir(path: Path, what: str = "output folder") -> Path:
    """Check that `path` can be (or already is) a writable folder, creating nothing yet."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise GenbotError(f"{what} {path}: exists and is not a folder")
    ancestor = path
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise GenbotError(f"{what} {path}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise GenbotError(f"{what} {path}: {ancestor} is not writable")
    return path


def output_file(path: Path, what: str) -> Path:
    """Check, before any compute, that `path` can be written as a file; create nothing."""
    path = Path(path)
    if path.is_dir():
        raise GenbotError(f"{what} {path}: is a folder, expected a file path")
    parent = path.parent
    if not parent.exists():
        raise GenbotError(f"{what} {path}: folder {parent} does not exist")
    if not parent.is_dir():
        raise GenbotError(f"{what} {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise GenbotError(f"{what} {path}: not writable")
    return path


def read_jsonl(path: Path) -> list[Any]:
    """The rows of a JSON-lines log; a line cut by a kill ends what can be trusted."""
    rows: list[Any] = []
    if Path(path).is_file():
        for line in Path(path).read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                break
    return rows


def read_json(path: Path, what: str = "file") -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise GenbotError(f"{what} {path}: not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise GenbotError(f"{what} {path}: not valid JSON ({e})") from None


def read_safetensors(path: Path, with_tensors: bool = True, what: str = "policy") -> tuple[dict[str, Any], dict[str, Any]]:
    """A safetensors file's tensors (empty unless `with_tensors`) and its `genbot` JSON metadata.

    safetensors holds no code, so a crafted file can at worst be refused here, with one line.
    """
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(path), framework="pt") as f:
            meta = json.loads((f.metadata() or {}).get("genbot", "{}"))
            tensors = {k: f.get_tensor(k) for k in f.keys()} if with_tensors else {}
    except (SafetensorError, OSError, ValueError) as e:
        raise GenbotError(f"{what} {path}: not a readable safetensors file ({e})") from None
    if not isinstance(meta, dict):
        raise GenbotError(f"{what} {path}: its metadata is not a JSON object")
    return tensors, meta


def read_torch(path: Path, what: str, map_location: str = "cpu") -> Any:
    """A torch checkpoint with `weights_only=True` (tensors and plain containers; a pickle that would
    run code is refused, never executed), any failure as one line naming the file."""
    import warnings

    import torch

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return torch.load(path, map_location=map_location, weights_only=True)
    except FileNotFoundError:
        raise GenbotError(f"{what} {path}: not found") from None
    except IsADirectoryError:
        raise GenbotError(f"{what} {path}: is a folder, expected a checkpoint file") from None
    except Exception as e:
        text = str(e)
        reason = ("it holds Python objects beyond tensors (a pickle that could run code): refused" if "Weights only load failed" in text
                  else text.splitlines()[0][:200] if text else type(e).__name__)
        raise GenbotError(f"{what} {path}: not a readable GenBot checkpoint ({reason})") from None
