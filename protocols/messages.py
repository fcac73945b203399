"""Message envelopes: plain tuples ``(tag, kind, corr, body)``.

An envelope is built once and then only read, so it is a tuple, not an object:

- ``tag``:  a :class:`Tag` (TELL, QUESTION or REPLY);
- ``kind``: a small non-negative int, normally a :class:`Kind`;
- ``corr``: the correlation id, ``0`` for a TELL and ``1 .. MAX_CORR`` otherwise;
- ``body``: a flat tuple of at most :data:`MAX_BODY` ints, each in ``INT_MIN .. INT_MAX``.

The limits are checked at the wire by :mod:`protocols.codec`; the constructors here only
normalise ``kind`` to a plain int (so an envelope looks the same whether or not it went through
the codec) and ``body`` to a tuple, because they are on the hot path.
"""

from __future__ import annotations

from collections.abc import Iterable
from enum import IntEnum

__all__ = [
    "INT_MAX",
    "INT_MIN",
    "MAX_BODY",
    "MAX_CORR",
    "MAX_KIND",
    "QUESTION",
    "REPLY",
    "TELL",
    "Envelope",
    "Kind",
    "Tag",
    "describe",
    "question",
    "reply",
    "tell",
]

Envelope = tuple[int, int, int, tuple[int, ...]]


class Tag(IntEnum):
    """What an envelope is: a one-way TELL, a QUESTION that expects a REPLY, or the REPLY."""

    TELL = 0
    QUESTION = 1
    REPLY = 2


class Kind(IntEnum):
    """Message kinds. Values are part of the wire format: add new ones, never renumber."""

    MOVE_DIRECTION = 1
    PUSH_ME = 2
    INIT_LMAIN = 3
    INIT_LCHILD = 4
    STOP_BEING_FRONTEND = 5
    BECOME_TRUE_FRONTEND = 6
    BECOME_BACKEND = 7
    BECOME_FREE = 8
    READY_TO_DIS = 9
    DIS_READY = 10
    ASM_READY = 11
    REVERSE_DIRECTION = 12
    CHANGE_DIRECTION = 13
    ACK_REVERSE_DIRECTION = 14
    CONTROLLER = 15
    DEMO = 16
    FLOOD = 17
    PING = 18
    BACK_CLEAR = 19
    STATUS = 20
    ACK_CHANGE_DIRECTION = 21
    BECOME_HEADLESS = 22
    JUNCTION = 23


# Plain-int aliases of the tags, for comparisons on the hot path.
TELL = 0
QUESTION = 1
REPLY = 2

MAX_KIND = 0xFFFF  # kinds fit in 16 bits on the wire
MAX_CORR = 0x7FFFFFFF  # correlation ids wrap within 31 bits and are never 0
MAX_BODY = 16  # at most this many ints in a body
INT_MIN = -(2**31)  # body ints are signed 32-bit
INT_MAX = 2**31 - 1


def tell(kind: int, body: Iterable[int] = ()) -> Envelope:
    """A one-way message: no reply, no retransmission."""
    return (TELL, int(kind), 0, tuple(body))


def question(kind: int, corr: int, body: Iterable[int] = ()) -> Envelope:
    """A question with correlation id ``corr`` (the asker repeats it until replied)."""
    return (QUESTION, int(kind), corr, tuple(body))


def reply(kind: int, corr: int, body: Iterable[int] = ()) -> Envelope:
    """The reply to the question of the same ``kind`` and ``corr``."""
    return (REPLY, int(kind), corr, tuple(body))


def _name(enum: type[IntEnum], value: object) -> str:
    try:
        return enum(value).name  # type: ignore[call-arg]
    except (ValueError, TypeError):
        return repr(value)


def describe(env: object) -> str:
    """A one-line human rendering, e.g. ``QUESTION INIT_LCHILD #7 (1, -2)``; never raises."""
    if not isinstance(env, tuple) or len(env) != 4:
        return f"<not an envelope: {env!r}>"
    tag, kind, corr, body = env
    text = f"{_name(Tag, tag)} {_name(Kind, kind)}"
    if corr != 0:
        text += f" #{corr}"
    return f"{text} {body!r}"
