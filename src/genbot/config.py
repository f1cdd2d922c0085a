"""Typed config trees: dataclasses rebuilt from JSON and changed by `--set path.to.field=JSON`.

One mechanism serves both directions a run's config travels: `config.json` written at training
time is read back as the same dataclasses (`from_dict`, every value checked against its field's
type), and a command line changes any field by its dotted path (`apply_sets`), typed the same way.
No library is used: `tyro` builds a whole CLI from dataclasses, while GenBot keeps its argparse
commands and needs only dotted overrides on top of them, about 80 lines here.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from typing import Any

from genbot.errors import GenbotError


def _check(value: Any, hint: Any, where: str) -> Any:
    """`value` (decoded JSON) as `hint` wants it: tuples from lists, nested dataclasses from objects."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        errors = []
        for option in options:
            try:
                return _check(value, option, where)
            except GenbotError as e:
                errors.append(str(e))
        raise GenbotError(errors[0])
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise GenbotError(f"{where}: expected an object of {hint.__name__} fields, got {json.dumps(value)}")
        return from_dict(hint, value, where)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise GenbotError(f"{where}: expected a list, got {json.dumps(value)}")
        inner = args[0] if args else Any
        if len(args) == 2 and args[1] is Ellipsis or len(args) == 1:
            return tuple(_check(v, inner, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise GenbotError(f"{where}: expected a list of {len(args)} values, got {json.dumps(value)}")
        return tuple(_check(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin is dict:
        if not isinstance(value, dict):
            raise GenbotError(f"{where}: expected an object, got {json.dumps(value)}")
        return {str(k): _check(v, args[1], f"{where}.{k}") for k, v in value.items()}
    if hint is Any:
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise GenbotError(f"{where}: expected true or false, got {json.dumps(value)}")
        return value
    if hint is int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise GenbotError(f"{where}: expected an integer, got {json.dumps(value)}")
        return value
    if hint is float:
        if not isinstance(value, (int, float)) or isinstance(value, bool) or value != value or abs(value) == float("inf"):
            raise GenbotError(f"{where}: expected a finite number, got {json.dumps(value)}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise GenbotError(f"{where}: expected a string, got {json.dumps(value)}")
        return value
    raise GenbotError(f"{where}: cannot set a field of type {hint}")


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def from_dict(cls: type, data: dict[str, Any], where: str = "config", ignore: dict[str, Any] | None = None) -> Any:
    """A `cls` from its JSON form; unknown keys are an error unless `ignore` lists them (with the
    value they must have: a retired field read from an older file)."""
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    values = {}
    for key, value in data.items():
        if key in names:
            values[key] = _check(value, hints[key], f"{where}.{key}")
        elif ignore is not None and key in ignore:
            if value != ignore[key]:
                raise GenbotError(f"{where}.{key} {json.dumps(value)}: retired, and only {json.dumps(ignore[key])} can still be read")
        else:
            raise GenbotError(f"{where}.{key}: no such field in {cls.__name__} (fields: {', '.join(sorted(names))})")
    return cls(**values)


def to_dict(obj: Any) -> dict[str, Any]:
    return dataclasses.asdict(obj)


def parse_set(text: str) -> tuple[list[str], Any]:
    """`path.to.field=JSON` -> (path, value); a bare word that is not JSON is taken as a string."""
    path, sep, raw = text.partition("=")
    if not sep or not path:
        raise GenbotError(f"--set {text}: expected path.to.field=JSON, e.g. env.randomization.action_delay_chance=0.2")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return path.split("."), value


def apply_set(obj: Any, path: list[str], value: Any, where: str) -> Any:
    """A copy of the dataclass `obj` with the field at `path` set to `value`, typed against it."""
    name, rest = path[0], path[1:]
    fields = {f.name for f in dataclasses.fields(obj)}
    if name not in fields:
        raise GenbotError(f"--set {where}: no field {name!r} in {type(obj).__name__} (fields: {', '.join(sorted(fields))})")
    hint = _hints(type(obj))[name]
    current = getattr(obj, name)
    if rest:
        if not dataclasses.is_dataclass(current):
            raise GenbotError(f"--set {where}: {name} is a {type(current).__name__}, not a group of fields")
        new = apply_set(current, rest, value, where)
    else:
        new = _check(value, hint, f"--set {where}")
    return dataclasses.replace(obj, **{name: new})


def apply_sets(roots: dict[str, Any], assignments: list[str] | None) -> dict[str, Any]:
    """Apply `--set` assignments to named config roots (`env`, `expert`, ...); one error line for an
    unknown root or field and for a wrong type."""
    out = dict(roots)
    for text in assignments or []:
        path, value = parse_set(text)
        if path[0] not in out:
            raise GenbotError(f"--set {text}: unknown config {path[0]!r} here (expected {' or '.join(repr(k) for k in out)})")
        if len(path) < 2:
            raise GenbotError(f"--set {text}: name a field, e.g. {path[0]}.seed=1")
        out[path[0]] = apply_set(out[path[0]], path[1:], value, text.partition("=")[0])
    return out
