"""Generic machinery for typed configuration: dataclass sections, TOML files and
`--set key=value` overrides, validated against field types and metadata.

A field's metadata may hold: "min", "max" (inclusive bounds), "choices", "length"
(exact list length), "min_length", and "doc" (one line shown in the docs and errors).
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import types
import typing
from pathlib import Path
from typing import Any, TypeVar, get_args, get_origin, get_type_hints

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on 3.10
    import tomli as tomllib

from station.errors import ConfigError

T = TypeVar("T")
_DOTTED_KEY = re.compile(r"[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*")


MAX_CONFIG_BYTES = 1024 * 1024  # a station configuration is a few kB


def read_toml(path: Path) -> dict[str, Any]:
    """A TOML file as dicts: UTF-8 (a byte-order mark, as Windows editors write, is
    accepted); anything else raises ConfigError naming the file."""
    try:
        if path.is_dir():
            raise ConfigError(f"config file {path} is a directory")
        with path.open("rb") as fh:
            raw = fh.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except OSError as exc:
        raise ConfigError(f"config file {path} cannot be read: {exc.strerror}") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"config file {path} is over {MAX_CONFIG_BYTES // 1024} kB: "
                          "not a station configuration")
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ConfigError(
            f"config file {path} is not UTF-8 text (byte 0x{raw[exc.start]:02x} on line "
            f"{line}): save it as UTF-8"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"config file {path} nests too deeply") from None


def parse_override(text: str) -> tuple[list[str], Any]:
    """`a.b=value` -> (["a", "b"], value); the value is read as TOML, else as a string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"override {text!r} must look like section.key=value")
    if not _DOTTED_KEY.fullmatch(key):
        raise ConfigError(f"override {text[:80]!r}: {key[:60]!r} is not a dotted key like "
                          "section.key")
    raw = raw.strip()
    if any(c in raw for c in "\n\r"):
        raise ConfigError(f"override {key}: the value must be on one line")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        value = raw  # bare words are strings: --set platform.port=/dev/ttyUSB0
    return key.split("."), value


def set_dotted(tree: dict[str, Any], path: list[str], value: Any) -> None:
    node = tree
    for part in path[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"config key {'.'.join(path)}: {part} is a value, not a section")
        node = child
    node[path[-1]] = value


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp)).replace("typing.", "")


def _coerce(key: str, tp: Any, value: Any, meta: dict[str, Any]) -> Any:
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if value is None or value == "none":
            return None
        return _coerce(key, args[0], value, meta)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config key {key} must be a list, got {value!r}")
        (item_tp, *_) = get_args(tp) or (Any,)
        items = [_coerce(f"{key}[{i}]", item_tp, v, {}) for i, v in enumerate(value)]
        if "length" in meta and len(items) != meta["length"]:
            raise ConfigError(f"config key {key} needs exactly {meta['length']} values")
        if "min_length" in meta and len(items) < meta["min_length"]:
            raise ConfigError(f"config key {key} needs at least {meta['min_length']} values")
        for i, item in enumerate(items):
            _check_range(f"{key}[{i}]", item, meta)
        return tuple(items) if origin is tuple else items
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"config key {key} must be true or false, got {value!r}")
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"config key {key} must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"config key {key} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"config key {key} must be finite, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"config key {key} must be a string, got {value!r}")
        return value
    raise ConfigError(f"config key {key} has unsupported type {_type_name(tp)}")


def _check_range(key: str, value: Any, meta: dict[str, Any]) -> None:
    if "choices" in meta and value not in meta["choices"]:
        allowed = ", ".join(map(str, meta["choices"]))
        raise ConfigError(f"config key {key} is {value!r}; allowed: {allowed}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if "min" in meta and value < meta["min"]:
            raise ConfigError(f"config key {key} is {value}; it must be >= {meta['min']}")
        if "max" in meta and value > meta["max"]:
            raise ConfigError(f"config key {key} is {value}; it must be <= {meta['max']}")


def build(cls: type[T], data: dict[str, Any], prefix: str = "") -> T:
    """Build dataclass `cls` from nested dicts, defaults for what is missing.

    Unknown keys and bad values raise ConfigError naming the dotted key.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"config section {prefix.rstrip('.') or '(root)'} must be a table")
    hints = get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for name in data:
        if name not in known:
            where = prefix.rstrip(".") or "the top level"
            valid = ", ".join(sorted(known))
            shown = name if _DOTTED_KEY.fullmatch(name) else repr(name[:60])
            raise ConfigError(f"unknown config key {prefix}{shown} (valid in {where}: {valid})")
    kwargs: dict[str, Any] = {}
    for name, fld in known.items():
        if name not in data:
            continue
        tp = hints[name]
        key = f"{prefix}{name}"
        if dataclasses.is_dataclass(tp):
            kwargs[name] = build(tp, data[name], prefix=f"{key}.")  # type: ignore[arg-type]
        else:
            meta = dict(fld.metadata)
            value = _coerce(key, tp, data[name], meta)
            if get_origin(tp) not in (list, tuple):
                _check_range(key, value, meta)
            kwargs[name] = value
    return cls(**kwargs)


def to_dict(obj: Any) -> dict[str, Any]:
    """A dataclass config as plain TOML/JSON-ready dicts."""
    out: dict[str, Any] = {}
    for fld in dataclasses.fields(obj):
        value = getattr(obj, fld.name)
        if dataclasses.is_dataclass(value):
            out[fld.name] = to_dict(value)
        elif isinstance(value, tuple):
            out[fld.name] = list(value)
        else:
            out[fld.name] = value
    return out


def describe(cls: type, prefix: str = "") -> list[tuple[str, str, Any, str]]:
    """(key, type, default, doc) for every leaf of a config class, for the docs."""
    rows: list[tuple[str, str, Any, str]] = []
    hints = get_type_hints(cls)
    default = cls()
    for fld in dataclasses.fields(cls):
        tp = hints[fld.name]
        if dataclasses.is_dataclass(tp):
            rows.extend(describe(tp, f"{prefix}{fld.name}."))  # type: ignore[arg-type]
        else:
            rows.append(
                (f"{prefix}{fld.name}", _type_name(tp), getattr(default, fld.name),
                 fld.metadata.get("doc", ""))
            )
    return rows
