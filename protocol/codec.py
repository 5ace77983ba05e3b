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
    if dataclasses.is_dataclass(obj):
        return {f.name: _to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [_to_plain(x) for x in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):  # numpy array or scalar
        return obj.tolist()
    return obj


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


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _build(cls: type, body: Any, path: str) -> Any:
    if not isinstance(body, dict):
        raise DecodeError("bad_field", f"{path}: expected a map")
    fields = dataclasses.fields(cls)
    names = {f.name for f in fields}
    extra = set(body) - names
    if extra:
        raise DecodeError("bad_field", f"{path}: unknown field {sorted(map(str, extra))[0]}")
    hints = _hints(cls)
    values = {}
    for f in fields:
        where = f"{path}.{f.name}"
        if f.name not in body:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise DecodeError("bad_field", f"{where}: missing")
            continue
        values[f.name] = _check(hints[f.name], body[f.name], f.metadata, where)
    return cls(**values)


def _check(hint: Any, value: Any, meta: typing.Mapping[str, Any], where: str) -> Any:
    origin = typing.get_origin(hint)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DecodeError("bad_field", f"{where}: expected a number")
        value = float(value)
        if not math.isfinite(value):
            raise DecodeError("bad_field", f"{where}: not finite")
        _check_range(value, meta, where)
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise DecodeError("bad_field", f"{where}: expected an integer")
        _check_range(value, meta, where)
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise DecodeError("bad_field", f"{where}: expected true/false")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise DecodeError("bad_field", f"{where}: expected a string")
        if len(value) > meta.get("max_len", _DEFAULT_MAX_STR):
            raise DecodeError("bad_field", f"{where}: string too long")
        choices = meta.get("choices")
        if callable(choices):
            choices = choices()
        if choices is not None and value not in choices:
            raise DecodeError("bad_field", f"{where}: {value[:32]!r} not one of {choices}")
        if "pattern" in meta and not re.fullmatch(meta["pattern"], value):
            raise DecodeError("bad_field", f"{where}: {value[:32]!r} is not a valid id")
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list):
            raise DecodeError("bad_field", f"{where}: expected a list")
        if len(args) == 2 and args[1] is Ellipsis:
            if len(value) > meta.get("max_len", _DEFAULT_MAX_LIST):
                raise DecodeError("bad_field", f"{where}: too many items ({len(value)})")
            item_meta = {k: v for k, v in meta.items() if k != "max_len"}
            return tuple(_check(args[0], v, item_meta, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise DecodeError("bad_field", f"{where}: expected {len(args)} items, got {len(value)}")
        item_meta = {k: v for k, v in meta.items() if k != "unit_norm"}
        out = tuple(_check(a, v, item_meta, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
        if meta.get("unit_norm") and abs(math.sqrt(sum(x * x for x in out)) - 1.0) > _UNIT_NORM_TOL:
            raise DecodeError("bad_field", f"{where}: not a unit vector")
        return out
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return _build(hint, value, where)
    raise TypeError(f"codec cannot check {hint!r} at {where}")  # a programming error, not bad input


def _check_range(value: float | int, meta: typing.Mapping[str, Any], where: str) -> None:
    rng = meta.get("rng")
    if rng is not None and not (rng[0] <= value <= rng[1]):
        raise DecodeError("out_of_range", f"{where}: {value} not in [{rng[0]}, {rng[1]}]")
