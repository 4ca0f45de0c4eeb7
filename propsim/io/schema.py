"""Strict YAML-to-dataclass loading: unknown keys, wrong types and bad values name file, key and
reason.

A field's constraints live in its metadata (``gt``, ``ge``, ``le``, ``choices``), so each config
class is a plain declaration and this module is the only place that validates.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from importlib import resources
from pathlib import Path

import yaml

from propsim.io.errors import UserError

Range = tuple[float, float]
Vec3 = tuple[float, float, float]


def spec(default=dataclasses.MISSING, **checks):
    """A dataclass field with validation checks: gt, ge, le (bounds), choices (allowed values)."""
    return dataclasses.field(default=default, metadata=checks)


def find_yaml(name: str | Path, builtin: Path, kind: str) -> Path:
    """A YAML file: ``name`` itself when that file exists, else the built-in ``builtin/name.yaml``
    (a bare name such as ``quad_b``, with or without ``.yaml``). Built-ins ship inside the
    package, so they are found from any working folder and from an installed wheel."""
    path = Path(name)
    if path.is_file() or path.parent != Path("."):
        return path  # a file, or a path that the loader will say it cannot read
    shipped = builtin / path.with_suffix(".yaml").name
    if shipped.is_file():
        return shipped
    names = ", ".join(sorted(p.stem for p in builtin.glob("*.yaml")))
    raise UserError(f"{kind} {str(name)!r}: no such file, nor a built-in {kind} "
                    f"(built-in: {names})")


def builtin_folder(package: str, *parts: str) -> Path:
    """A folder of YAML files shipped inside ``package`` (package data)."""
    return Path(str(resources.files(package).joinpath(*parts)))


def load_yaml_file(path: str | Path) -> dict:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise UserError(f"{path}: not valid YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise UserError(f"{path}: expected a mapping of keys at the top level")
    return data


def build(cls, data, where: str, source: str):
    """Build dataclass ``cls`` from a YAML mapping; ``where`` is the dotted key path so far."""
    if not isinstance(data, dict):
        raise UserError(f"{source}: {where or 'top level'}: expected a mapping, got {_kind(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            hint = difflib.get_close_matches(str(key), fields, n=1)
            also = f" (did you mean '{hint[0]}'?)" if hint else ""
            raise UserError(f"{source}: {_join(where, key)}: unknown key{also}")
    values = {}
    for name, f in fields.items():
        key = _join(where, name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise UserError(f"{source}: {key}: required key is missing")
            continue
        values[name] = _convert(hints[name], data[name], key, source)
        _check(values[name], f.metadata, key, source)
    obj = cls(**values)
    problem = obj.problem() if hasattr(obj, "problem") else None
    if problem:
        bad_key, reason = problem
        raise UserError(f"{source}: {_join(where, bad_key)}: {reason}")
    return obj


def _convert(hint, value, key, source):
    if dataclasses.is_dataclass(hint):
        return build(hint, value, key, source)
    origin = typing.get_origin(hint)
    if origin is tuple and typing.get_args(hint)[-1] is Ellipsis:  # tuple[X, ...]: a list
        if not isinstance(value, (list, tuple)):
            raise UserError(f"{source}: {key}: expected a list, got {_kind(value)} {value!r}")
        return tuple(_convert(typing.get_args(hint)[0], v, key, source) for v in value)
    if origin is tuple:
        items = typing.get_args(hint)
        if not isinstance(value, (list, tuple)) or len(value) != len(items):
            raise UserError(f"{source}: {key}: expected a list of {len(items)} numbers, "
                            f"got {value!r}")
        out = tuple(_convert(t, v, key, source) for t, v in zip(items, value))
        if hint == Range and out[0] > out[1]:
            raise UserError(f"{source}: {key}: range [{out[0]}, {out[1]}] has min above max")
        return out
    if origin in (typing.Union, types.UnionType):  # Optional[X], X | None
        if value is None:
            return None
        inner = [t for t in typing.get_args(hint) if t is not type(None)][0]
        return _convert(inner, value, key, source)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserError(f"{source}: {key}: expected a number, got {_kind(value)} {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise UserError(f"{source}: {key}: expected an integer, got {_kind(value)} {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise UserError(f"{source}: {key}: expected text, got {_kind(value)} {value!r}")
        return value
    raise TypeError(f"schema cannot load type {hint}")  # a bug in a config class, not user input


def _check(value, checks, key, source):
    if value is None:
        return
    numbers = value if isinstance(value, tuple) else (value,)
    for v in numbers:
        if "gt" in checks and not v > checks["gt"]:
            raise UserError(f"{source}: {key}: must be greater than {checks['gt']}, got {v}")
        if "ge" in checks and not v >= checks["ge"]:
            raise UserError(f"{source}: {key}: must be at least {checks['ge']}, got {v}")
        if "le" in checks and not v <= checks["le"]:
            raise UserError(f"{source}: {key}: must be at most {checks['le']}, got {v}")
    if "choices" in checks and value not in checks["choices"]:
        allowed = ", ".join(checks["choices"])
        raise UserError(f"{source}: {key}: must be one of {allowed}, got {value!r}")


def to_dict(obj) -> dict:
    """A dataclass as plain YAML/JSON types (tuples become lists)."""
    def plain(v):
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v
    return plain(dataclasses.asdict(obj))


def _join(where, key):
    return f"{where}.{key}" if where else str(key)


def _kind(value):
    return {dict: "a mapping", list: "a list", str: "text", bool: "true/false",
            type(None): "nothing"}.get(type(value), type(value).__name__)
