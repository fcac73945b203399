"""Mail: the actor messages one host sends another, as the payload of one ``MAIL`` frame.

A letter is one actor message in flight between hosts,
``(sent in round, src, stamp, dest, face, envelope, due)``.  A mail payload is
``[batch, meta]``: ``batch`` is one :func:`protocols.codec.encode_batch` frame of the
letters' ``(dest, face, envelope)``, ``meta`` a msgpack array of every letter's
``sent``, then every ``src``, ``stamp`` and ``due``.

:func:`unpack_mail` is what a host does with mail from the wire: the batch passes the
codec's validation, and every letter's ints are checked (non-negative, module ids in
range, due after sent), or :class:`MailError` says why the whole mail is dropped.
:class:`HostTransport` is the transport of one actor host: it keeps its own modules'
letters and the ones other hosts mail it in per-step buckets, and batches the letters
for other hosts.  All of this is compiled with the runtime core (``setup.py``).
"""

from __future__ import annotations

from collections.abc import Iterable
from operator import itemgetter
from typing import Any

import msgpack

from protocols import codec
from protocols.ingress import KNOWN_KINDS

from .base import Transport

__all__ = ["HostTransport", "Letter", "MailError", "pack_mail", "unpack_mail"]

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


_sent_src = itemgetter(0, 1)  # (round sent, sender): the canonical order of a bucket


class HostTransport(Transport):
    """The transport of one actor host: envelopes to its own modules wait in
    per-step buckets; envelopes to another host's modules are batched per host
    and handed to ``post(host, letters)`` on :meth:`flush`, once a round.

    On :meth:`release` a bucket is delivered in the canonical order
    ``(round sent, sender id)``, each sender's messages in the order it sent
    them: the order of the in-process synchronous run, whatever order the
    frames of the other hosts arrived in."""

    def __init__(self, host_of: Any, me: int, n_hosts: int) -> None:
        self.now = 0
        self.host_of = host_of  # module id -> host index (a bytes/bytearray or list)
        self.me = me
        self._later: dict[int, list] = {}
        self._out: list[list] = [[] for _ in range(n_hosts)]
        self._count = 0
        self.post = None  # callable(host, letters), set by the host service
        self.sent_remote = 0
        self.received_remote = 0

    def send(self, src: int, stamp: int, dest: int, face_in: int, env: tuple, due: int) -> None:
        letter = (self.now, src, stamp, dest, face_in, env, due)
        h = self.host_of[dest]
        if h != self.me:
            self._out[h].append(letter)
            self.sent_remote += 1
            return
        bucket = self._later.get(due)
        if bucket is None:
            self._later[due] = bucket = []
        bucket.append(letter)
        self._count += 1

    def receive(self, letters: Iterable[Letter]) -> None:
        """Letters from another host's ``MAIL`` frame."""
        later = self._later
        n = 0
        for letter in letters:
            due = letter[6]
            bucket = later.get(due)
            if bucket is None:
                later[due] = bucket = []
            bucket.append(letter)
            n += 1
        self._count += n
        self.received_remote += n

    def release(self, now: int) -> None:
        self.now = now
        if not self._later:
            return
        deliver = self.deliver
        for due in sorted([d for d in self._later if d <= now]):
            bucket = self._later.pop(due)
            self._count -= len(bucket)
            bucket.sort(key=_sent_src)  # stable: each sender's own order is kept
            for letter in bucket:
                deliver(letter[1], letter[2], letter[3], letter[4], letter[5])

    def flush(self) -> None:
        post = self.post
        out = self._out
        for h in range(len(out)):
            if h == self.me:
                continue
            letters = out[h]
            out[h] = []
            post(h, letters)  # type: ignore[misc]

    @property
    def in_flight(self) -> int:
        return self._count + sum([len(x) for x in self._out])
