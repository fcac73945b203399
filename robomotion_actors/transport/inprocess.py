"""The in-process transport: envelopes go straight into mailboxes, or wait in
per-step buckets when they are due later.

With ``encode=True`` every envelope travels as msgpack bytes and is read back at
delivery through the wire's one door, ``protocols.ingress.Ingress``: whatever is
not a well-formed envelope of a known kind between two modules of the run is
dropped and counted (``wire_counts``), never raised.  ``receive`` takes raw frames
as if they came from outside (a fuzzer, a bridge), through the same door.
"""

from __future__ import annotations

from protocols import codec
from protocols.ingress import MAX_FRAME, Ingress

from .base import Transport


class InProcessTransport(Transport):
    """Delivers within one process.  With ``encode=True`` every envelope goes
    through the msgpack codec, as it would on the wire."""

    def __init__(self, *, encode: bool = False, max_frame: int = MAX_FRAME) -> None:
        self.now = 0
        self.encode = encode
        self._later: dict[int, list[tuple[int, int, int, int, object]]] = {}
        self._count = 0
        self._raw: dict[int, list[tuple[int, int, int, int, object]]] = {}  # from receive()
        self._max_frame = max_frame
        self.ingress = Ingress(0, max_frame=max_frame)

    def attach(self, n_modules: int) -> None:
        self.n_modules = n_modules
        self.ingress = Ingress(n_modules, max_frame=self._max_frame)

    @property
    def wire_counts(self) -> dict[str, int]:
        """Frames read back and messages dropped at the ingress, by reason."""
        return dict(self.ingress.counts)

    def receive(
        self, src: int, stamp: int, dest: int, face_in: int, frame: bytes, due: int
    ) -> None:
        """A raw one-envelope frame from module ``src`` to ``dest``, due at step ``due``,
        as if it came over the wire: checked at delivery, dropped and counted if bad."""
        if due <= self.now:
            self._admit(src, stamp, dest, face_in, frame)
            return
        self._raw.setdefault(due, []).append((src, stamp, dest, face_in, frame))
        self._count += 1

    def _admit(self, src: int, stamp: int, dest: int, face: int, payload: object) -> None:
        """Read a frame back through the ingress; deliver it if it passes."""
        if type(face) is not int or not 0 <= face < 6:
            self.ingress.counts["frames"] += 1
            self.ingress.counts["dropped_malformed"] += 1
            return
        env = self.ingress.envelope(payload, src=src, dest=dest)
        if env is not None:
            self.deliver(src, stamp, dest, face, env)

    def send(self, src: int, stamp: int, dest: int, face_in: int, env: tuple, due: int) -> None:
        payload: object = codec.encode(env) if self.encode else env
        if due <= self.now:
            if self.encode:
                self._admit(src, stamp, dest, face_in, payload)
            else:
                self.deliver(src, stamp, dest, face_in, env)
            return
        bucket = self._later.get(due)
        if bucket is None:
            self._later[due] = bucket = []
        bucket.append((src, stamp, dest, face_in, payload))
        self._count += 1

    def release(self, now: int) -> None:
        self.now = now
        if self._raw:
            for due in sorted(d for d in self._raw if d <= now):
                bucket = self._raw.pop(due)
                self._count -= len(bucket)
                for src, stamp, dest, face, frame in bucket:
                    self._admit(src, stamp, dest, face, frame)
        if not self._later:
            return
        for due in sorted(d for d in self._later if d <= now):
            bucket = self._later.pop(due)
            self._count -= len(bucket)
            deliver = self.deliver
            if self.encode:
                for src, stamp, dest, face, payload in bucket:
                    self._admit(src, stamp, dest, face, payload)
            else:
                for src, stamp, dest, face, env in bucket:
                    deliver(src, stamp, dest, face, env)  # type: ignore[arg-type]

    @property
    def in_flight(self) -> int:
        return self._count
