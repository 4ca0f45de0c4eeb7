"""Strict YAML-to-dataclass loading: unknown keys, wrong types and bad values name file, key and
reason.

A field's constraints live in its metadata (``gt``, ``ge``, ``le``, ``choices``, ``slug``), so
each config class is a plain declaration and this module is the only place that validates.
Every number must be finite. The YAML itself is read defensively (``read_yaml_text``): a size
cap, text only, a nesting cap, no aliases (an alias bomb is refused before it is expanded) and
no duplicate keys.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from importlib import resources
from pathlib import Path

import yaml

from propsim.io.errors import UserError

Range = tuple[float, float]
Vec3 = tuple[float, float, float]

MAX_YAML_BYTES = 1_000_000  # configs are a few kB; anything larger is not one of ours
MAX_YAML_DEPTH = 32  # configs nest three or four levels
# A name that becomes part of a file name: letters, digits, _ . -, never a path or a dot-name.
SLUG = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,79}")
# YAML 1.1 reads 1e9 (no dot) as text; such a number is meant as a number.
_EXPONENT_TEXT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def spec(default=dataclasses.MISSING, **checks):
    """A dataclass field with validation checks: gt, ge, le (bounds), choices (allowed values),
    slug (a safe file-name part)."""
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
    data = parse_yaml(read_yaml_text(path), path)
    if not isinstance(data, dict):
        raise UserError(f"{path}: expected a mapping of keys at the top level")
    return data


def read_yaml_text(path: Path) -> str:
    """The text of a YAML file: a regular file, at most MAX_YAML_BYTES, UTF-8, no NUL."""
    try:
        if not path.is_file():
            raise UserError(f"{path}: cannot read: not a regular file" if path.exists()
                            else f"{path}: cannot read: no such file")
        with open(path, "rb") as handle:
            raw = handle.read(MAX_YAML_BYTES + 1)
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_YAML_BYTES:
        raise UserError(f"{path}: larger than {MAX_YAML_BYTES // 1000} kB; not a config file")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text file (not UTF-8); expected YAML") from None
    if "\0" in text:
        raise UserError(f"{path}: not a text file (holds NUL bytes); expected YAML")
    return text


def parse_yaml(text: str, source) -> object:
    """Safe YAML with limits checked on the event stream first (which PyYAML builds without
    recursion): nesting deeper than MAX_YAML_DEPTH and aliases are refused before anything is
    built, so neither a recursion limit nor an alias bomb is ever reached."""
    try:
        depth = 0
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                raise UserError(f"{source}: line {event.start_mark.line + 1}: YAML aliases "
                                f"(*{event.anchor}) are not allowed in config files")
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    raise UserError(f"{source}: line {event.start_mark.line + 1}: nested more "
                                    f"than {MAX_YAML_DEPTH} levels deep")
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        raise UserError(f"{source}: not valid YAML: {str(exc).splitlines()[0]}") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (PyYAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # an unhashable key; the base class reports it
                continue
            if duplicate:
                raise yaml.YAMLError(f"line {key_node.start_mark.line + 1}: key {key!r} is "
                                     f"given twice")
        return super().construct_mapping(node, deep)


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
    if isinstance(value, str) and hint in (float, int) and _EXPONENT_TEXT.fullmatch(value):
        value = float(value)  # 1e9: YAML 1.1 text, a number to every reader
        if hint is int and value.is_integer() and math.isfinite(value):
            value = int(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserError(f"{source}: {key}: expected a number, got {_kind(value)} {value!r}")
        if not math.isfinite(value):
            raise UserError(f"{source}: {key}: must be a finite number, got {value}")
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
    if checks.get("slug") and not (SLUG.fullmatch(value) and ".." not in value):
        raise UserError(f"{source}: {key}: must be a plain name (letters, digits, _ . -, at "
                        f"most 80, no path), got {value!r}")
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
