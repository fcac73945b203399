"""The question-reply layer (paper section 3.4): retransmission, correlation, duplicates.

An asker repeats its question until the reply comes or it stops wanting it; the responder answers
each question; duplicates of either are harmless. Role code never sees any of this: it asks with
:meth:`Endpoint.ask`, answers in ``on_question`` and hears the answer once in ``on_reply``, and the
runtime wires each received envelope through :func:`dispatch`.

State is constant-size per module: at most one outstanding question per ``(face, kind)`` (asking
again replaces it with a fresh correlation id) and one remembered reply per ``(face, kind)``. Both
tables are allocated lazily, so a module that never asks, or never answers, holds ``None``.

Messages only travel between adjacent modules, and modules move, so a message on a face may come
from a different module than the last one. A reply is accepted only if its ``(face, kind, corr)``
matches an outstanding question, and a remembered reply is re-sent only for the same
``(face, kind, corr)``. Correlation ids therefore start at a point derived from ``origin`` (pass the
module id) so that neighbours do not count through the same ids.

A question whose corr is a little behind the last one answered on its ``(face, kind)`` is a late
copy of a question its asker has replaced: it is dropped, never run. That comparison is only
meaningful for one asker, so the runtime must call :meth:`Endpoint.forget` on a face whose
neighbour changed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, Protocol

from .messages import MAX_CORR, QUESTION, REPLY, TELL, Envelope

__all__ = ["STALE_WINDOW", "Endpoint", "Role", "corr_start", "dispatch"]

# A (face, kind) as one int, face << 16 | kind (kinds fit in 16 bits): no tuple to build and hash
# a lookup, and the ints sort in (face, kind) order.
Key = int
Send = Callable[[int, Envelope], object]

# An asker's corr ids increase by one per question, so a question whose corr is a little behind
# the last one answered on its (face, kind) is a late copy of a question already replaced.
STALE_WINDOW = 1024


def corr_start(origin: int) -> int:
    """The first correlation id of the endpoint of module ``origin``: spread over 1 .. MAX_CORR."""
    x = (origin * 0x9E3779B97F4A7C15 + 0x632BE59BD9B4E019) & 0xFFFFFFFFFFFFFFFF
    x = ((x ^ (x >> 31)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    x ^= x >> 29
    return x % MAX_CORR + 1


class Endpoint:
    """One module's question-reply state: outstanding questions and remembered replies."""

    __slots__ = ("_corr", "_out", "_answered", "remembered")

    def __init__(self, origin: int = 0) -> None:
        self._corr = corr_start(origin)  # the next correlation id to use
        # key of (face, kind) -> [question envelope, tick of last transmission or None], kept sorted
        self._out: dict[Key, list[Any]] | None = None
        # key of (face, kind) -> the reply envelope last sent for a question on that face and kind
        self._answered: dict[Key, Envelope] | None = None
        # Bit f set: some reply on face f is remembered (read it to skip a forget()).
        self.remembered = 0

    def __repr__(self) -> str:
        out = [(k >> 16, k & 0xFFFF) for k in sorted(self._out)] if self._out else []
        answered = [(k >> 16, k & 0xFFFF) for k in sorted(self._answered)] if self._answered else []
        return f"<Endpoint asking={out} answered={answered}>"

    # -- asker side ---------------------------------------------------------------------------

    def ask(self, face: int, kind: int, body: Iterable[int] = ()) -> None:
        """Start asking ``kind`` on ``face``, replacing any question on that (face, kind).

        The question goes out at the next :meth:`due` and is repeated until its reply is matched
        or it is cancelled. Calling ``ask`` again restarts it with a fresh correlation id, so a
        role that wants to keep asking the same thing should use :meth:`keep_asking`.
        """
        corr = self._corr
        self._corr = corr + 1 if corr < MAX_CORR else 1
        kind = int(kind)  # plain ints on the wire and in traces, even if given a Kind
        entry = [(QUESTION, kind, corr, tuple(body)), None]
        key = face << 16 | kind
        out = self._out
        if out is None:
            self._out = {key: entry}
        elif key in out:
            out[key] = entry  # keeps its place in the order
        else:
            last = next(reversed(out))
            out[key] = entry
            if key < last:  # keep the table sorted, so that due() needs no sort
                self._out = dict(sorted(out.items()))

    def keep_asking(self, face: int, kind: int, body: Iterable[int] = ()) -> bool:
        """Ask unless the same question (same body) is already outstanding; True if (re)started."""
        body = tuple(body)
        out = self._out
        if out is not None:
            entry = out.get(face << 16 | kind)
            if entry is not None and entry[0][3] == body:
                return False
        self.ask(face, kind, body)
        return True

    def cancel(self, face: int, kind: int) -> bool:
        """Stop asking ``kind`` on ``face``; True if such a question was outstanding."""
        out = self._out
        if out is None or out.pop(face << 16 | kind, None) is None:
            return False
        if not out:
            self._out = None
        return True

    def cancel_all(self) -> None:
        """Stop asking everything."""
        self._out = None

    def asking(self, face: int, kind: int) -> bool:
        """Whether a question of ``kind`` on ``face`` is outstanding."""
        out = self._out
        return out is not None and face << 16 | kind in out

    def outstanding(self, face: int, kind: int) -> Envelope | None:
        """The question envelope outstanding on (face, kind), or None (for tracing and tests)."""
        out = self._out
        entry = None if out is None else out.get(face << 16 | kind)
        return None if entry is None else entry[0]

    @property
    def pending(self) -> bool:
        """Whether any question is outstanding."""
        return self._out is not None

    def due(self, tick: int, retry_every: int = 1) -> list[tuple[int, Envelope]]:
        """The ``(face, question)`` pairs to transmit at ``tick``, ordered by (face, kind).

        A question is due the first time ``due`` is called after it was asked, and again once at
        least ``retry_every`` ticks have passed since it was last transmitted.
        """
        out = self._out
        if out is None:
            return []
        if retry_every < 1:
            raise ValueError(f"retry_every must be at least 1, got {retry_every}")
        sent = []
        for key, entry in out.items():
            last = entry[1]
            if last is None or tick - last >= retry_every:
                entry[1] = tick
                sent.append((key >> 16, entry[0]))
        return sent

    def match_reply(self, face: int, env: Envelope) -> tuple[int, ...] | None:
        """If ``env`` answers the outstanding question on ``face``, close it and return the body.

        Anything else (not a reply, a stale or duplicate reply, a reply to a replaced or cancelled
        question, a reply meant for another module) gives ``None``.
        """
        out = self._out
        if out is None or env[0] != REPLY:
            return None
        key = face << 16 | env[1]
        entry = out.get(key)
        if entry is None:
            return None
        question = entry[0]
        if question[2] != env[2]:
            return None
        del out[key]
        if not out:
            self._out = None
        return env[3]

    # -- responder side -----------------------------------------------------------------------

    def cached_reply(self, face: int, env: Envelope) -> Envelope | None:
        """The reply already sent for this very question (same face, kind, corr), or ``None``."""
        answered = self._answered
        if answered is None or env[0] != QUESTION:
            return None
        rep = answered.get(face << 16 | env[1])
        if rep is not None and rep[2] == env[2]:
            return rep
        return None

    def stale(self, face: int, env: Envelope) -> bool:
        """Is ``env`` a late copy of a question the asker has since replaced?

        The neighbour on ``face`` numbers its questions in increasing order; one whose
        corr is at most :data:`STALE_WINDOW` behind the last answered one on this
        ``(face, kind)`` was overtaken by a newer question (reordering). Running the
        role on it would undo the newer question, so it is dropped. The runtime calls
        :meth:`forget` when the neighbour on a face changes, so corrs of different
        askers are never compared.
        """
        answered = self._answered
        if answered is None:
            return False
        old = answered.get(face << 16 | env[1])
        return old is not None and 0 < (old[2] - env[2]) % MAX_CORR <= STALE_WINDOW

    def answer(self, face: int, env: Envelope, body: Iterable[int]) -> Envelope:
        """Build the reply to question ``env`` and remember it as the one for (face, kind).

        One reply is remembered per (face, kind): a question with another corr replaces it,
        except a late copy of a question the asker has already replaced (see :meth:`stale`;
        :func:`dispatch` drops those before they get here). Such a copy is answered but does
        not evict the reply to the question still being asked.
        """
        if env[0] != QUESTION:
            raise ValueError(f"can only answer a QUESTION, got tag {env[0]!r}")
        kind = env[1]
        corr = env[2]
        rep = (REPLY, kind, corr, tuple(body))
        self.remembered |= 1 << face
        answered = self._answered
        if answered is None:
            self._answered = {face << 16 | kind: rep}
        else:
            key = face << 16 | kind
            old = answered.get(key)
            if old is None or not 0 < (old[2] - corr) % MAX_CORR <= STALE_WINDOW:
                answered[key] = rep
        return rep

    def forget(self, face: int | None = None) -> None:
        """Drop the remembered replies on ``face`` (all faces if None), e.g. after a move."""
        if face is None:
            self._answered = None
            self.remembered = 0
            return
        bit = 1 << face
        if not self.remembered & bit:  # the common case, on every contact change
            return
        self.remembered &= ~bit
        answered = self._answered
        if answered is None:
            return
        for key in [k for k in answered if k >> 16 == face]:
            del answered[key]
        if not answered:
            self._answered = None


class Role(Protocol):
    """The hooks :func:`dispatch` calls; a role's own logic, free of any reliability concern."""

    def on_tell(self, ctx: Any, face: int, kind: int, body: tuple[int, ...]) -> None: ...

    def on_question(
        self, ctx: Any, face: int, kind: int, body: tuple[int, ...]
    ) -> Iterable[int] | None:
        """Return the reply body, or None if not ready to answer (the asker keeps asking)."""
        ...

    def on_reply(self, ctx: Any, face: int, kind: int, body: tuple[int, ...]) -> None: ...


def dispatch(ep: Endpoint, role: Role, ctx: Any, face: int, env: Envelope, send: Send) -> None:
    """Deliver one received envelope: to the role, to the reply cache, or to nowhere.

    - TELL: ``role.on_tell``.
    - QUESTION: a question already answered gets the same reply again without calling the role;
      a late copy of a replaced question (:meth:`Endpoint.stale`) is dropped; otherwise
      ``role.on_question`` runs and, unless it returns None, its reply is sent back on ``face``
      and remembered.
    - REPLY: ``role.on_reply`` if it answers an outstanding question, once; otherwise dropped.
    """
    tag = env[0]
    if tag == TELL:
        role.on_tell(ctx, face, env[1], env[3])
    elif tag == QUESTION:
        cached = ep.cached_reply(face, env)
        if cached is not None:
            send(face, cached)
            return
        if ep.stale(face, env):
            return
        body = role.on_question(ctx, face, env[1], env[3])
        if body is not None:
            send(face, ep.answer(face, env, body))
    elif tag == REPLY:
        body = ep.match_reply(face, env)
        if body is not None:
            role.on_reply(ctx, face, env[1], body)
    else:
        raise ValueError(f"unknown tag {tag!r} in envelope {env!r}")
