"""Mail: the actor messages one host sends another, as the payload of one ``MAIL`` frame.

A letter is one actor message in flight between hosts,
``(sent in round, src, stamp, dest, face, envelope, due)``.  A mail payload is
``[batch, meta]``: ``batch`` is one :func:`protocols.codec.encode_batch` frame of the
letters' ``(dest, face, envelope)``, ``meta`` a msgpack array of every letter's
``sent``, then every ``src``, ``stamp`` and ``due``.

:func:`unpack_mail` is what a host does with mail from the wire: the batch passes the
codec's validation, and every letter's ints are checked (non-negative, module ids in
range, due after sent), or :class:`MailError` says why the whole mail is dropped.
Both functions are plain loops, compiled with the runtime core (``setup.py``).
"""

from __future__ import annotations

from typing import Any

import msgpack

from protocols import codec
from protocols.ingress import KNOWN_KINDS

__all__ = ["Letter", "MailError", "pack_mail", "unpack_mail"]

Letter = tuple[int, int, int, int, int, tuple, int]


class MailError(ValueError):
    """A mail payload is not well formed; the message says why."""


def pack_mail(letters: Any) -> tuple[bytes, bytes]:
    """The ``[batch, meta]`` payload of ``letters``; :class:`protocols.codec.CodecError`
    if an envelope is malformed."""
    n = len(letters)
    addressed: list = [None] * n
    meta: list = [0] * (4 * n)
    i = 0
    for letter in letters:
        sent, src, stamp, dest, face, env, due = letter
        addressed[i] = (dest, face, env)
        meta[i] = sent
        meta[n + i] = src
        meta[2 * n + i] = stamp
        meta[3 * n + i] = due
        i += 1
    return codec.encode_batch(addressed), msgpack.packb(meta)


def unpack_mail(payload: Any, n_modules: int) -> list[Letter]:
    """The letters of a mail payload for a run of ``n_modules`` modules;
    :class:`MailError` if it is malformed."""
    if type(payload) is not tuple or len(payload) != 2:
        raise MailError("mail is [batch, meta]")
    batch, meta = payload
    if type(batch) is not bytes or type(meta) is not bytes:
        raise MailError("mail parts must be bytes")
    try:
        items = codec.decode_batch(batch)
    except codec.CodecError as e:
        raise MailError(str(e)) from None
    try:
        unpacked = msgpack.unpackb(meta, use_list=False)
    except Exception as e:  # msgpack raises several unrelated types
        raise MailError(f"mail meta: {type(e).__name__}") from None
    n = len(items)
    if type(unpacked) is not tuple or len(unpacked) != 4 * n:
        raise MailError("mail meta must hold 4 ints a message")
    ints: tuple = unpacked
    out: list = [None] * n
    for i in range(n):
        sent = ints[i]
        src = ints[n + i]
        stamp = ints[2 * n + i]
        due = ints[3 * n + i]
        if (
            type(sent) is not int
            or type(src) is not int
            or type(stamp) is not int
            or type(due) is not int
            or sent < 0
            or src < 0
            or stamp < 0
        ):
            raise MailError("mail meta must be non-negative ints")
        dest, face, env = items[i]
        if src >= n_modules or dest >= n_modules:
            raise MailError("a module id is out of range")
        if due <= sent:
            raise MailError("a message is due before it was sent")
        if env[1] not in KNOWN_KINDS:
            raise MailError("a message of a kind no role knows")
        out[i] = (sent, src, stamp, dest, face, env, due)
    return out
