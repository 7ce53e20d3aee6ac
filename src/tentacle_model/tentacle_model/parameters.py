"""
Typed, validated parameter files.

Every physical constant of the virtual plant lives in one YAML file (see
``config/bench.yaml``). This module turns such a file into frozen dataclasses and refuses
anything it does not understand, naming the file and the key: an unknown key, a missing
key, a value of the wrong type, or a value outside its documented range.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ParameterError(ValueError):
    """A parameter file or value that cannot be used; the message says what and where."""


def bounded(*, low: float | None = None, high: float | None = None, doc: str = "",
            default: Any = dataclasses.MISSING) -> Any:
    """Return a dataclass field with an inclusive numeric range checked on load."""
    metadata = {"low": low, "high": high, "doc": doc}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def _check_number(value: Any, field: dataclasses.Field, where: str) -> float:
    if isinstance(value, str):  # YAML 1.1 reads 1.0e9 without a sign as a string
        try:
            value = float(value)
        except ValueError:
            raise ParameterError(f"{where}: expected a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{where}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{where}: must be finite, got {value}")
    low, high = field.metadata.get("low"), field.metadata.get("high")
    what = f" ({field.metadata['doc']})" if field.metadata.get("doc") else ""
    if low is not None and value < low:
        raise ParameterError(f"{where}: {value} is below its minimum {low}{what}")
    if high is not None and value > high:
        raise ParameterError(f"{where}: {value} is above its maximum {high}{what}")
    return value


def from_mapping(cls: type[T], data: Any, where: str) -> T:
    """Build dataclass ``cls`` from a mapping, validating every key (recursively)."""
    if not isinstance(data, dict):
        raise ParameterError(f"{where}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ParameterError(f"{where}: unknown key(s) {', '.join(unknown)} "
                             f"(known: {', '.join(fields)})")
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for name, field in fields.items():
        key_where = f"{where} {name}" if where.endswith(":") else f"{where}.{name}"
        if name not in data:
            if field.default is dataclasses.MISSING \
                    and field.default_factory is dataclasses.MISSING:
                raise ParameterError(f"{key_where}: missing")
            continue
        values[name] = _convert(hints[name], data[name], field, key_where)
    return cls(**values)


def _convert(hint: Any, value: Any, field: dataclasses.Field, where: str) -> Any:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return from_mapping(hint, value, where)
    if hint is float:
        return _check_number(value, field, where)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"{where}: expected an integer, got {value!r}")
        _check_number(value, field, where)
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ParameterError(f"{where}: expected a string, got {value!r}")
        return value
    if origin is typing.Literal:
        if value not in typing.get_args(hint):
            raise ParameterError(f"{where}: {value!r} is not one of {typing.get_args(hint)}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"{where}: expected a list, got {value!r}")
        inner = typing.get_args(hint)[0]
        return tuple(_convert(inner, item, field, f"{where}[{i}]") for i, item in enumerate(value))
    raise ParameterError(f"{where}: unsupported parameter type {hint}")  # pragma: no cover


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping, turning I/O and syntax problems into ParameterError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParameterError(f"{path}: parameter file not found") from None
    except OSError as error:
        raise ParameterError(f"{path}: cannot read parameter file: {error.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ParameterError(f"{path}: not valid YAML: {error}") from None
    if not isinstance(data, dict):
        raise ParameterError(f"{path}: expected a mapping at the top level")
    return data


def with_overrides(params: T, **overrides: Any) -> T:
    """
    Copy of nested frozen dataclass ``params`` with dotted-path overrides.

    ``with_overrides(p, **{"load.force_n": 3.0})``; each value is validated like the file.
    """
    for dotted, value in overrides.items():
        params = _replace_path(params, dotted.split("."), value, dotted)
    return params


def _replace_path(obj: Any, path: list[str], value: Any, dotted: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(obj)}
    name = path[0]
    if name not in fields:
        raise ParameterError(f"override {dotted}: no parameter '{name}'")
    if len(path) == 1:
        hint = typing.get_type_hints(type(obj))[name]
        return dataclasses.replace(obj,
                                   **{name: _convert(hint, value, fields[name],
                                                     f"override {dotted}")})
    return dataclasses.replace(obj,
                               **{name: _replace_path(getattr(obj, name), path[1:], value,
                                                      dotted)})
