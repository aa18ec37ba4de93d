"""Strict mapping of plain data (TOML, JSON) onto frozen configuration dataclasses.

Every configuration object of the package is a frozen dataclass. Files map
onto them through :func:`from_dict`, which is deliberately unforgiving: an
unknown key, a missing required key, a value of the wrong type or one that the
dataclass's own validation rejects raises :class:`ConfigError` naming the file,
the dotted key, the value and what is allowed.

Unions of dataclasses (for example road events) are told apart by their
``kind`` field, a ``Literal`` with one value.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin

__all__ = ["ConfigError", "from_dict", "load_toml", "to_dict"]

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value is wrong; the message says where and what to change."""


def _fail(source: str, where: str, message: str) -> typing.NoReturn:
    loc = f"{source}: " if source else ""
    key = f"key '{where}': " if where else ""
    raise ConfigError(f"{loc}{key}{message}")


def _type_name(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is str:
        return "a string"
    if tp is bool:
        return "true or false"
    if get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if dataclasses.is_dataclass(tp):
        return f"a table ({tp.__name__})"
    return str(tp)


def _is_union(tp: Any) -> bool:
    return get_origin(tp) in (Union, types.UnionType)


def _convert(tp: Any, value: Any, source: str, where: str) -> Any:
    origin = get_origin(tp)
    if tp is Any:
        return value
    if _is_union(tp):
        members = get_args(tp)
        if value is None and type(None) in members:
            return None
        non_none = [m for m in members if m is not type(None)]
        dcs = [m for m in non_none if dataclasses.is_dataclass(m)]
        if dcs and len(dcs) == len(non_none) and len(dcs) > 1:
            return _convert_tagged(dcs, value, source, where)
        if len(non_none) == 1:
            # An optional value: the member's own error names the nested key and value.
            return _convert(non_none[0], value, source, where)
        errors = []
        for m in non_none:
            try:
                return _convert(m, value, source, where)
            except ConfigError as exc:
                errors.append(str(exc))
        _fail(
            source,
            where,
            f"value {value!r} is not " + " or ".join(_type_name(m) for m in non_none),
        )
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed or (type(value) is bool and not any(a is value for a in allowed)):
            _fail(
                source,
                where,
                f"value {value!r} is not allowed; use one of "
                + ", ".join(repr(a) for a in allowed),
            )
        return value
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            _fail(source, where, f"value {value!r} should be a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, source, f"{where}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            _fail(source, where, f"value {value!r} should be a list of {len(args)} items")
        return tuple(
            _convert(a, v, source, f"{where}[{i}]")
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if dataclasses.is_dataclass(tp):
        if dataclasses.is_dataclass(value) and isinstance(value, tp):
            return value
        return from_dict(tp, value, source=source, where=where)
    if tp is bool:
        if not isinstance(value, bool):
            _fail(source, where, f"value {value!r} should be true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(source, where, f"value {value!r} should be an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            _fail(source, where, f"value {value!r} should be a number")
        if not math.isfinite(float(value)):
            _fail(source, where, f"value {value!r} should be a finite number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            _fail(source, where, f"value {value!r} should be a string")
        return value
    raise TypeError(f"config type {tp!r} at {where!r} is not supported")  # programming error


def _kind_of(cls: Any) -> str:
    hints = typing.get_type_hints(cls)
    kind = hints.get("kind")
    if kind is None or get_origin(kind) is not Literal or len(get_args(kind)) != 1:
        raise TypeError(f"{cls.__name__} needs a field kind: Literal['...'] to be in a union")
    return get_args(kind)[0]


def _convert_tagged(classes: list[Any], value: Any, source: str, where: str) -> Any:
    by_kind = {_kind_of(c): c for c in classes}
    if dataclasses.is_dataclass(value) and type(value) in classes:
        return value
    if not isinstance(value, dict):
        _fail(source, where, f"value {value!r} should be a table with a 'kind' key")
    kind = value.get("kind")
    if not isinstance(kind, str) or kind not in by_kind:
        _fail(
            source,
            f"{where}.kind" if where else "kind",
            f"value {kind!r} is not allowed; use one of {', '.join(map(repr, by_kind))}",
        )
    return from_dict(by_kind[kind], value, source=source, where=where)


def from_dict(cls: type[T], data: Any, *, source: str = "", where: str = "") -> T:
    """Build the frozen dataclass ``cls`` from a mapping, strictly.

    Parameters
    ----------
    cls : type
        A dataclass type.
    data : mapping
        Plain data (from TOML or JSON).
    source : str
        The file the data came from, for messages.
    where : str
        Dotted key prefix of ``data`` inside that file, for messages.

    Raises
    ------
    ConfigError
        Naming the file, key and value, for unknown keys, missing keys, wrong
        types or values the dataclass rejects.
    """
    if not isinstance(data, dict):
        _fail(source, where, f"value {data!r} should be a table ({cls.__name__})")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(data) - set(fields))
    if unknown:
        key = f"{where}.{unknown[0]}" if where else unknown[0]
        _fail(
            source,
            key,
            f"unknown key (value {data[unknown[0]]!r}); allowed keys here: "
            + ", ".join(sorted(fields)),
        )
    kwargs = {}
    for name, f in fields.items():
        key = f"{where}.{name}" if where else name
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                _fail(source, key, f"missing ({_type_name(hints[name])} is required here)")
            continue
        kwargs[name] = _convert(hints[name], data[name], source, key)
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:
        _fail(source, where, str(exc))


def to_dict(obj: Any) -> Any:
    """Plain data (dicts, lists, numbers, strings) of a configuration dataclass.

    The inverse of :func:`from_dict`: ``from_dict(type(x), to_dict(x)) == x``.
    ``None`` values are dropped, since TOML has no null.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {}
        for f in dataclasses.fields(obj):
            if not f.init:
                continue
            v = to_dict(getattr(obj, f.name))
            if v is not None:
                out[f.name] = v
        return out
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


#: Largest TOML file read [bytes]; scenarios and studies are a few kB.
MAX_TOML_BYTES = 10_000_000


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, turning syntax errors into :class:`ConfigError` naming the file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_TOML_BYTES + 1)
        if len(data) > MAX_TOML_BYTES:
            raise ConfigError(
                f"{p}: larger than {MAX_TOML_BYTES // 1_000_000} MB; a configuration file is a "
                "few kB (is it the right file?)"
            )
        return tomllib.loads(data.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{p}: not UTF-8 text (byte {exc.object[exc.start : exc.start + 1]!r} at offset "
            f"{exc.start}); TOML files are UTF-8"
        ) from None
    except RecursionError:
        raise ConfigError(f"{p}: not valid TOML: nested too deeply") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
