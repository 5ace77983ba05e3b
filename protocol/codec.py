"""msgpack encoding of protocol messages, and the strict decoder every receiver uses.

Wire form: a msgpack map {"type": <class name>, "v": <VERSION>, "body": {field: value}}, nested
messages as maps of their fields. `decode` checks, in order: size, msgpack, envelope, known and
expected type, version, then every field (presence, type, finite numbers, bounds from the field
metadata, unit quaternions/normals) and raises `DecodeError(reason)` on the first problem. It never
raises anything else on bad bytes.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import typing
from typing import Any, TypeVar

import msgpack

from protocol.errors import DecodeError
from protocol.messages import MESSAGE_TYPES

MAX_MESSAGE_BYTES = 256 * 1024  # the largest message a receiver accepts [bytes]
_DEFAULT_MAX_STR = 256
_DEFAULT_MAX_LIST = 1024
_UNIT_NORM_TOL = 1e-3

T = TypeVar("T")

_BY_NAME: dict[str, type[Any]] = {cls.__name__: cls for cls in MESSAGE_TYPES}


def encode(msg: Any) -> bytes:
    """Bytes of a protocol message (a dataclass from protocol/messages.py)."""
    cls = type(msg)
    if cls.__name__ not in _BY_NAME:
        raise TypeError(f"not a protocol message: {cls.__name__}")
    return msgpack.packb({"type": cls.__name__, "v": cls.VERSION, "body": _to_plain(msg)}, use_bin_type=True)


def _to_plain(obj: Any) -> Any:
    names = _FIELD_NAMES.get(type(obj))
    if names is not None:
        return {n: _to_plain(getattr(obj, n)) for n in names}
    if isinstance(obj, (tuple, list)):
        return [_to_plain(x) for x in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):  # numpy array or scalar
        return obj.tolist()
    if dataclasses.is_dataclass(obj):  # (every protocol message is in _FIELD_NAMES: a stray dataclass)
        return {f.name: _to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    return obj


def _all_dataclasses(roots: tuple[type, ...]) -> dict[type, tuple[str, ...]]:
    """Every message class and the dataclasses nested in it: their field names, in order."""
    out: dict[type, tuple[str, ...]] = {}
    todo = list(roots)
    while todo:
        cls = todo.pop()
        if cls in out:
            continue
        out[cls] = tuple(f.name for f in dataclasses.fields(cls))
        for hint in typing.get_type_hints(cls).values():
            for t in (hint, *typing.get_args(hint)):
                if isinstance(t, type) and dataclasses.is_dataclass(t):
                    todo.append(t)
    return out


_FIELD_NAMES = _all_dataclasses(MESSAGE_TYPES)


def decode(data: bytes, expected: type[T] | tuple[type, ...] | None = None) -> T:
    """The message in `data`, or DecodeError naming what was wrong.

    `expected` restricts the accepted types (a message of another type is `unexpected_type`).
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise DecodeError("not_bytes", type(data).__name__)
    if len(data) > MAX_MESSAGE_BYTES:
        raise DecodeError("oversized", f"{len(data)} bytes > {MAX_MESSAGE_BYTES}")
    try:
        raw = msgpack.unpackb(bytes(data), raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types on garbage
        raise DecodeError("not_msgpack", type(exc).__name__) from None
    if not isinstance(raw, dict) or set(raw) != {"type", "v", "body"}:
        raise DecodeError("bad_envelope", "expected keys type, v, body")
    name, version, body = raw["type"], raw["v"], raw["body"]
    cls = _BY_NAME.get(name) if isinstance(name, str) else None
    if cls is None:
        raise DecodeError("unknown_type", repr(name)[:64])
    if expected is not None:
        allowed = expected if isinstance(expected, tuple) else (expected,)
        if cls not in allowed:
            raise DecodeError("unexpected_type", name)
    if not isinstance(version, int) or isinstance(version, bool) or version != cls.VERSION:
        raise DecodeError("wrong_version", f"{name} v{version!r}, this build speaks v{cls.VERSION}")
    return _build(cls, body, name)


Checker = typing.Callable[[Any, str], Any]  # (value, where it sits) -> the checked value


@functools.cache
def _plan(cls: type) -> tuple[frozenset[str], tuple[tuple[str, bool, Checker], ...]]:
    """How to check a class's body, worked out once: its field names, and per field whether it
    is required and its checker."""
    hints = typing.get_type_hints(cls)
    fields = dataclasses.fields(cls)
    plan = tuple(
        (
            f.name,
            f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING,
            _checker(hints[f.name], dict(f.metadata)),
        )
        for f in fields
    )
    return frozenset(f.name for f in fields), plan


def _build(cls: type, body: Any, path: str) -> Any:
    if not isinstance(body, dict):
        raise DecodeError("bad_field", f"{path}: expected a map")
    names, plan = _plan(cls)
    if len(body) > len(names) or not names.issuperset(body):
        extra = set(body) - names
        raise DecodeError("bad_field", f"{path}: unknown field {sorted(map(str, extra))[0]}")
    values = {}
    for name, required, check in plan:
        if name not in body:
            if required:
                raise DecodeError("bad_field", f"{path}.{name}: missing")
            continue
        values[name] = check(body[name], f"{path}.{name}")
    return cls(**values)


def _checker(hint: Any, meta: dict[str, Any]) -> Checker:
    """The checker of one field: its type, finite numbers, the bounds of its metadata."""
    rng = meta.get("rng")
    if hint is float:

        def check_float(value: Any, where: str) -> float:
            if value.__class__ is not float:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise DecodeError("bad_field", f"{where}: expected a number")
                value = float(value)
            if not math.isfinite(value):
                raise DecodeError("bad_field", f"{where}: not finite")
            if rng is not None and not (rng[0] <= value <= rng[1]):
                raise DecodeError("out_of_range", f"{where}: {value} not in [{rng[0]}, {rng[1]}]")
            return value

        return check_float
    if hint is int:

        def check_int(value: Any, where: str) -> int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise DecodeError("bad_field", f"{where}: expected an integer")
            if rng is not None and not (rng[0] <= value <= rng[1]):
                raise DecodeError("out_of_range", f"{where}: {value} not in [{rng[0]}, {rng[1]}]")
            return value

        return check_int
    if hint is bool:

        def check_bool(value: Any, where: str) -> bool:
            if not isinstance(value, bool):
                raise DecodeError("bad_field", f"{where}: expected true/false")
            return value

        return check_bool
    if hint is str:
        return _str_checker(meta)
    if typing.get_origin(hint) is tuple:
        return _tuple_checker(typing.get_args(hint), meta)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return lambda value, where: _build(hint, value, where)
    raise TypeError(f"codec cannot check {hint!r}")  # a programming error, not bad input


def _str_checker(meta: dict[str, Any]) -> Checker:
    max_len = meta.get("max_len", _DEFAULT_MAX_STR)
    choices = meta.get("choices")
    pattern = re.compile(meta["pattern"]) if "pattern" in meta else None

    def check_str(value: Any, where: str) -> str:
        if not isinstance(value, str):
            raise DecodeError("bad_field", f"{where}: expected a string")
        if len(value) > max_len:
            raise DecodeError("bad_field", f"{where}: string too long")
        allowed = choices() if callable(choices) else choices
        if allowed is not None and value not in allowed:
            raise DecodeError("bad_field", f"{where}: {value[:32]!r} not one of {allowed}")
        if pattern is not None and not pattern.fullmatch(value):
            raise DecodeError("bad_field", f"{where}: {value[:32]!r} is not a valid id")
        return value

    return check_str


def _tuple_checker(args: tuple, meta: dict[str, Any]) -> Checker:
    if len(args) == 2 and args[1] is Ellipsis:
        max_len = meta.get("max_len", _DEFAULT_MAX_LIST)
        item = _checker(args[0], {k: v for k, v in meta.items() if k != "max_len"})

        def check_list(value: Any, where: str) -> tuple:
            if not isinstance(value, list):
                raise DecodeError("bad_field", f"{where}: expected a list")
            if len(value) > max_len:
                raise DecodeError("bad_field", f"{where}: too many items ({len(value)})")
            return tuple([item(v, f"{where}[{i}]") for i, v in enumerate(value)])

        return check_list
    items = [_checker(a, {k: v for k, v in meta.items() if k != "unit_norm"}) for a in args]
    unit_norm = bool(meta.get("unit_norm"))
    n = len(args)

    def check_fixed(value: Any, where: str) -> tuple:
        if not isinstance(value, list):
            raise DecodeError("bad_field", f"{where}: expected a list")
        if len(value) != n:
            raise DecodeError("bad_field", f"{where}: expected {n} items, got {len(value)}")
        out = tuple([c(v, where) for c, v in zip(items, value)])
        if unit_norm and abs(math.sqrt(sum(x * x for x in out)) - 1.0) > _UNIT_NORM_TOL:
            raise DecodeError("bad_field", f"{where}: not a unit vector")
        return out

    return check_fixed
