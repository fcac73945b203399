"""The door from the wire: frames that arrive from outside become envelopes here, or
are dropped and counted, never raised and never kept.

Every transport that carries bytes (the in-process one with ``encode=True``, the
Zenoh one) hands what it receives to one :class:`Ingress`:

    gate = Ingress(n_modules=64)
    env = gate.envelope(frame)          # one envelope, or None (dropped, counted)
    for dest, face, env in gate.batch(frame):   # a batch frame's good messages
        ...
    gate.counts                          # {"frames": ..., "dropped_malformed": ..., ...}

What is dropped, and under which count: a frame longer than ``max_frame`` bytes
(``dropped_oversized``, before any unpacking), one that is not exactly a
well-formed envelope or batch (``dropped_malformed``: random bytes, a truncated or
corrupted frame, values of the wrong type or range), a message of a kind no role
knows (``dropped_unknown_kind``), and a message from or for a module outside
``0..n_modules-1`` (``dropped_unknown_module``).  Dropped frames leave nothing
behind, so a stream of hostile frames costs no memory.
"""

from __future__ import annotations

from collections.abc import Iterable

from .codec import Addressed, CodecError, decode, decode_batch
from .messages import Envelope, Kind

__all__ = ["COUNTS", "KNOWN_KINDS", "MAX_FRAME", "Ingress"]

MAX_FRAME = 1 << 24
"""Bytes in one frame (16 MiB: a batch of a round of 2 million modules' messages fits)."""

KNOWN_KINDS = frozenset(int(k) for k in Kind)
"""The message kinds some role handles (``protocols.messages.Kind``)."""

COUNTS = (
    "frames",
    "messages",
    "dropped_oversized",
    "dropped_malformed",
    "dropped_unknown_kind",
    "dropped_unknown_module",
)


class Ingress:
    """Decode and validate frames for ``n_modules`` modules; drop and count the rest."""

    __slots__ = ("n", "kinds", "max_frame", "counts")

    def __init__(
        self,
        n_modules: int,
        *,
        kinds: Iterable[int] = KNOWN_KINDS,
        max_frame: int = MAX_FRAME,
    ) -> None:
        self.n = n_modules
        self.kinds = frozenset(kinds)
        self.max_frame = max_frame
        self.counts = dict.fromkeys(COUNTS, 0)

    def _frame(self, frame: object) -> bool:
        counts = self.counts
        counts["frames"] += 1
        if isinstance(frame, bytes | bytearray | memoryview) and len(frame) > self.max_frame:
            counts["dropped_oversized"] += 1
            return False
        return True

    def known_module(self, mid: int) -> bool:
        """Whether ``mid`` names a module of this run."""
        return 0 <= mid < self.n

    def envelope(self, frame: object, *, src: int = 0, dest: int = 0) -> Envelope | None:
        """The envelope in a one-envelope frame sent from ``src`` to ``dest``, or ``None``
        (dropped and counted)."""
        if not self._frame(frame):
            return None
        try:
            env = decode(frame)  # type: ignore[arg-type]
        except CodecError:
            self.counts["dropped_malformed"] += 1
            return None
        if not (self.known_module(src) and self.known_module(dest)):
            self.counts["dropped_unknown_module"] += 1
            return None
        if env[1] not in self.kinds:
            self.counts["dropped_unknown_kind"] += 1
            return None
        self.counts["messages"] += 1
        return env

    def batch(self, frame: object) -> list[Addressed]:
        """The good messages of a batch frame; a malformed frame is dropped whole, a
        message for an unknown module or of an unknown kind on its own."""
        if not self._frame(frame):
            return []
        try:
            items = decode_batch(frame)  # type: ignore[arg-type]
        except CodecError:
            self.counts["dropped_malformed"] += 1
            return []
        counts = self.counts
        good = []
        for item in items:
            if not self.known_module(item[0]):
                counts["dropped_unknown_module"] += 1
            elif item[2][1] not in self.kinds:
                counts["dropped_unknown_kind"] += 1
            else:
                good.append(item)
        counts["messages"] += len(good)
        return good

    @property
    def dropped(self) -> int:
        """Frames and messages dropped, for every reason."""
        return sum(v for k, v in self.counts.items() if k.startswith("dropped_"))
