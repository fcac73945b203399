"""msgpack wire format for envelopes, with strict validation.

- one envelope  = one msgpack array ``[tag, kind, corr, [body...]]``;
- one batch frame = one msgpack array of ``[dest, face, [tag, kind, corr, [body...]]]``.

Envelopes are tuples, so they are packed as they are and unpacked (``use_list=False``) straight
back into tuples; the only per-message work is the validation, which is the point of this module:
everything that arrives from a transport goes through :func:`decode` or :func:`decode_batch`, and
any frame that is not exactly a well-formed envelope (or batch) raises :class:`CodecError`, never
another exception. :func:`encode` checks the same rules, so a bad envelope fails at its sender.
"""

from __future__ import annotations

import reprlib
from collections.abc import Iterable

import msgpack

from .messages import INT_MAX, INT_MIN, MAX_BODY, MAX_CORR, MAX_KIND, TELL, Envelope

__all__ = [
    "MAX_BATCH",
    "MAX_DEST",
    "CodecError",
    "decode",
    "decode_batch",
    "encode",
    "encode_batch",
]

MAX_DEST = 2**31 - 1  # destination module ids are non-negative 31-bit ints
MAX_BATCH = 1 << 20  # messages per batch frame
_N_FACES = 6

Addressed = tuple[int, int, Envelope]  # (dest, face, envelope)


class CodecError(ValueError):
    """A frame (or an envelope to encode) is not well formed; the message says why."""


_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxstring = _repr.maxother = 40


def _show(x: object) -> str:
    # Bounded repr for error messages: frames may be huge or deeply nested.
    return _repr.repr(x)


def _bad_int(x: object) -> bool:
    # msgpack (and Python) treat bool as an int; the wire format does not.
    return type(x) is not int and (not isinstance(x, int) or isinstance(x, bool))


def _check_env(env: object, i: int = -1) -> Envelope:
    """Validate an envelope (message ``i`` of a batch if i >= 0)."""
    # Fast path: plain ints everywhere (what msgpack yields) and every rule met.
    if type(env) is tuple and len(env) == 4:
        tag, kind, corr, body = env
        if (
            type(tag) is int
            and type(kind) is int
            and type(corr) is int
            and type(body) is tuple
            and 0 <= tag <= 2
            and 0 <= kind <= MAX_KIND
            and 0 <= corr <= MAX_CORR
            and (corr == 0) == (tag == TELL)
            and len(body) <= MAX_BODY
        ):
            for x in body:
                if type(x) is not int or not INT_MIN <= x <= INT_MAX:
                    break
            else:
                return env  # type: ignore[return-value]
    return _check_env_slowly(env, f"message {i}: " if i >= 0 else "")


def _check_env_slowly(env: object, where: str) -> Envelope:
    # Accepts int subclasses (Tag, Kind members) but not bool; says what is wrong.
    if type(env) is not tuple or len(env) != 4:
        raise CodecError(
            f"{where}envelope must be an array [tag, kind, corr, body], got {_show(env)}"
        )
    tag, kind, corr, body = env
    if _bad_int(tag) or not 0 <= tag <= 2:
        raise CodecError(f"{where}unknown tag {_show(tag)} (expected 0, 1 or 2)")
    if _bad_int(kind) or not 0 <= kind <= MAX_KIND:
        raise CodecError(f"{where}kind must be an int in 0..{MAX_KIND}, got {_show(kind)}")
    if _bad_int(corr) or not 0 <= corr <= MAX_CORR:
        raise CodecError(f"{where}corr must be an int in 0..{MAX_CORR}, got {_show(corr)}")
    if (corr == 0) != (tag == TELL):
        raise CodecError(f"{where}corr must be 0 exactly for a TELL, got tag {tag} corr {corr}")
    if type(body) is not tuple:
        raise CodecError(f"{where}body must be an array of ints, got {_show(body)}")
    if len(body) > MAX_BODY:
        raise CodecError(f"{where}body has {len(body)} items, at most {MAX_BODY} allowed")
    for i, x in enumerate(body):
        if _bad_int(x) or not INT_MIN <= x <= INT_MAX:
            raise CodecError(
                f"{where}body[{i}] must be an int in {INT_MIN}..{INT_MAX}, got {_show(x)}"
            )
    return env  # type: ignore[return-value]


def _check_addressed(item: object, i: int) -> Addressed:
    if type(item) is tuple and len(item) == 3:
        dest, face, env = item
        if (
            type(dest) is int
            and type(face) is int
            and 0 <= dest <= MAX_DEST
            and 0 <= face < _N_FACES
        ):
            _check_env(env, i)
            return item  # type: ignore[return-value]
    where = f"message {i}: "
    if type(item) is not tuple or len(item) != 3:
        raise CodecError(f"{where}must be an array [dest, face, envelope], got {_show(item)}")
    dest, face, env = item
    if _bad_int(dest) or not 0 <= dest <= MAX_DEST:
        raise CodecError(f"{where}dest must be an int in 0..{MAX_DEST}, got {_show(dest)}")
    if _bad_int(face) or not 0 <= face < _N_FACES:
        raise CodecError(f"{where}face must be an int in 0..{_N_FACES - 1}, got {_show(face)}")
    _check_env(env, i)
    return item  # type: ignore[return-value]


def _unpack(data: object) -> object:
    if not isinstance(data, bytes | bytearray | memoryview):
        raise CodecError(f"frame must be bytes, got {type(data).__name__}")
    if not data:
        raise CodecError("empty frame")
    try:
        return msgpack.unpackb(data, use_list=False, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types; all mean "malformed"
        raise CodecError(f"malformed msgpack: {type(exc).__name__}: {exc}") from exc


def _pack(obj: object) -> bytes:
    try:
        return msgpack.packb(obj)
    except Exception as exc:  # pragma: no cover - validation rejects what packb would
        raise CodecError(f"cannot encode: {type(exc).__name__}: {exc}") from exc


def encode(env: Envelope) -> bytes:
    """Pack one envelope into one msgpack array; :class:`CodecError` if it is malformed."""
    return _pack(_check_env(env))


def decode(data: bytes) -> Envelope:
    """Unpack and validate one envelope; :class:`CodecError` for anything malformed."""
    return _check_env(_unpack(data))


def encode_batch(messages: Iterable[Addressed]) -> bytes:
    """Pack ``(dest, face, envelope)`` messages into one frame; :class:`CodecError` if malformed."""
    items = tuple(messages)
    if len(items) > MAX_BATCH:
        raise CodecError(f"batch has {len(items)} messages, at most {MAX_BATCH} allowed")
    for i, item in enumerate(items):
        _check_addressed(item, i)
    return _pack(items)


def decode_batch(data: bytes) -> list[Addressed]:
    """Unpack and validate one batch frame into a list of ``(dest, face, envelope)``."""
    items = _unpack(data)
    if type(items) is not tuple:
        raise CodecError(f"batch frame must be an array of messages, got {_show(items)}")
    if len(items) > MAX_BATCH:
        raise CodecError(f"batch has {len(items)} messages, at most {MAX_BATCH} allowed")
    return [_check_addressed(item, i) for i, item in enumerate(items)]
