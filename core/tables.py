"""TOML tables <-> frozen config dataclasses: the one conversion every layer's config uses.

:func:`from_dict` builds a dataclass from a table (unknown keys are errors that list the valid
ones; values are coerced to the annotated types, nested dataclasses, enums, tuples and
``X | None`` included); :func:`to_dict` is its inverse; :func:`load_toml` / :func:`dump_toml`
read and write TOML files; :func:`deep_merge` overlays one table on another. A base module:
it knows no component, so each layer's config lives with its layer and the run file is composed
at the top (:mod:`landing.runs.config`)."""

from __future__ import annotations

import dataclasses
import enum
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any

from .errors import ConfigError

__all__ = ["from_dict", "to_dict", "load_toml", "dump_toml"]


MAX_ECHO = 80  # characters of a value an error message repeats


def _short(value: Any) -> str:
    """``repr(value)``, cut to :data:`MAX_ECHO` characters (a 1 MB value is not echoed back)."""
    text = repr(value)
    return text if len(text) <= MAX_ECHO else f"{text[:MAX_ECHO - 20]}... ({len(text)} characters)"


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def coerce(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return coerce(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: invalid value {_short(value)}")
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table of {tp.__name__} settings, got {_short(value)}")
        return from_dict(tp, value, where)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        if isinstance(value, tp):
            return value
        try:
            return tp(value)
        except ValueError:
            valid = ", ".join(repr(m.value) for m in tp)
            raise ConfigError(f"{where} = {_short(value)} is invalid (valid: {valid})") from None
    if origin is tuple:
        args = typing.get_args(tp)
        fixed = bool(args) and not (len(args) == 2 and args[1] is Ellipsis)
        what = f"a list of {len(args)} {_type_name(args[0])}s" if fixed else "a list"
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be {what}, got {_short(value)}")
        if fixed and len(value) != len(args):
            raise ConfigError(f"{where} must be {what}, got {len(value)} values")
        elems = args if fixed else [args[0] if args else Any] * len(value)
        return tuple(coerce(v, e, f"{where}[{i}]") for i, (v, e) in enumerate(zip(value, elems)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {_short(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {_short(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {_short(value)}")
        if not math.isfinite(value):
            raise ConfigError(f"{where} must be finite, got {_short(value)}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {_short(value)}")
        return value
    return value


def from_dict(cls: type, data: dict[str, Any], where: str = "") -> Any:
    """Build the dataclass ``cls`` from a TOML table; unknown keys and wrong types are errors."""
    if not isinstance(data, dict):
        raise ConfigError(f"{'[' + where + ']' if where else cls.__name__} must be a table of {cls.__name__} "
                          f"settings, got {_short(data)}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    prefix = f"{where}." if where else ""
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"unknown key '{prefix}{unknown[0]}' (valid keys{' in [' + where + ']' if where else ''}: "
                          f"{', '.join(names)})")
    kwargs = {k: coerce(v, hints[k], prefix + k) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ConfigError as exc:  # the table's name once, whether or not the dataclass already says it
        text = str(exc)
        raise ConfigError(f"{where + ': ' if where and not text.startswith(where) else ''}{text}") from None
    except TypeError as exc:
        raise ConfigError(f"{where or cls.__name__}: {exc}") from None


def to_dict(obj: Any) -> Any:
    """A dataclass (recursively) as plain TOML-ready values."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):  # a TOML basic string: backslash, quote and every control character escaped
        return '"' + "".join(_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if _is_control(c) else c) for c in v) + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ConfigError(f"cannot write {_short(v)} to TOML")


_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _is_control(c: str) -> bool:
    return ord(c) < 0x20 or ord(c) == 0x7F


MAX_DEPTH = 16  # tables and arrays nested in a run file (the deepest the schema has is 5)


def check_strings(data: Any, where: str = "", depth: int = 0) -> None:
    """No string in a parsed run file holds a control character (names are printed, logged and
    written back; a newline or NUL in one is a typo or an attack), and nothing nests deeper
    than :data:`MAX_DEPTH`: a ConfigError naming the key."""
    if depth > MAX_DEPTH:
        raise ConfigError(f"{where or 'the file'} nests tables or arrays more than {MAX_DEPTH} levels deep; "
                          f"a run file is at most {MAX_DEPTH} levels")
    if isinstance(data, dict):
        for k, v in data.items():
            key = f"{where}.{k}" if where else str(k)
            if any(_is_control(c) for c in str(k)):
                raise ConfigError(f"key {_short(str(k))} in {where or 'the file'} holds a control character; "
                                  f"use printable characters")
            check_strings(v, key, depth + 1)
    elif isinstance(data, list):
        for i, v in enumerate(data):
            check_strings(v, f"{where}[{i}]", depth + 1)
    elif isinstance(data, str) and any(_is_control(c) for c in data):
        raise ConfigError(f"{where} = {_short(data)} holds a control character (newline, tab, escape, NUL, ...); "
                          f"use printable characters")


def dump_toml(data: dict[str, Any]) -> str:
    """Minimal TOML writer for nested tables of scalars and lists (None values are left out)."""
    lines: list[str] = []

    def is_tables(v: Any) -> bool:
        return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)

    def table(d: dict[str, Any], path: list[str], header: str | None = None) -> None:
        scalars = [(k, v) for k, v in d.items() if not isinstance(v, dict) and not is_tables(v) and v is not None]
        subs = [(k, v) for k, v in d.items() if isinstance(v, dict)]
        arrays = [(k, v) for k, v in d.items() if is_tables(v)]
        if header is not None:
            lines.append(header)
        elif path and (scalars or not (subs or arrays)):
            lines.append(f"\n[{'.'.join(path)}]")
        for k, v in scalars:
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in subs:
            table(v, path + [k])
        for k, v in arrays:
            for item in v:
                table(item, path + [k], f"\n[[{'.'.join(path + [k])}]]")

    table(data, [])
    return "\n".join(lines).lstrip("\n") + "\n"


MAX_TOML_BYTES = 4 * 1024 * 1024  # a run file is a few KB; beyond this it is not one


def load_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; a missing, unreadable, oversized, non-UTF-8 or malformed file is a ConfigError."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if path.is_dir():
            raise ConfigError(f"config file {path} is a folder; pass a TOML file")
        if size > MAX_TOML_BYTES:
            raise ConfigError(f"config file {path} is {size / 2**20:.1f} MB; a run file is at most "
                              f"{MAX_TOML_BYTES // 2**20} MB of TOML")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_TOML_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} not found") from None
    except OSError as exc:
        raise ConfigError(f"config file {path} cannot be read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {path} is not UTF-8 text (byte {exc.start}: {raw[exc.start:exc.start + 1]!r}); "
                          f"save it as UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"config file {path} nests tables or arrays too deep; a run file is at most "
                          f"{MAX_DEPTH} levels") from None
    try:
        check_strings(data)
    except ConfigError as exc:
        raise ConfigError(f"config file {path}: {exc}") from None
    return data


def deep_merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """``a`` with ``b`` laid over it, tables merged key by key (neither is modified)."""
    out = dict(a)
    for k, v in b.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out
