"""Config dataclasses to and from JSON: `to_json_dict` (`dataclasses.asdict` with paths as strings)
and `from_dict`, which rebuilds nested dataclasses, tuples and paths from their field types."""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


def to_json_dict(obj: Any) -> dict[str, Any]:
    """A JSON-ready dict of a dataclass instance."""

    def conv(x: Any) -> Any:
        if isinstance(x, Path):
            return str(x)
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [conv(v) for v in x]
        return x

    return conv(dataclasses.asdict(obj))


def _build(tp: Any, value: Any) -> Any:
    if value is None:
        return None
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(tp):
            if arg is not type(None):
                try:
                    return _build(arg, value)
                except (TypeError, ValueError):
                    continue
        return value
    if origin is typing.Annotated:
        return _build(typing.get_args(tp)[0], value)
    if dataclasses.is_dataclass(tp) and isinstance(value, dict):
        return from_dict(tp, value)  # type: ignore[arg-type]
    if origin is tuple:
        args = typing.get_args(tp)
        inner = args[0] if args else Any
        return tuple(_build(inner, v) for v in value)
    if tp is Path:
        return Path(value)
    return value


def from_dict(cls: type[T], data: dict[str, Any]) -> T:
    """An instance of dataclass `cls` from `to_json_dict` output (unknown keys are an error)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = set(data) - names
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown settings {sorted(unknown)}")
    return cls(**{k: _build(hints[k], v) for k, v in data.items()})
