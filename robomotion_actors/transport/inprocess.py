"""The in-process transport: envelopes go straight into mailboxes, or wait in
per-step buckets when they are due later."""

from __future__ import annotations

from protocols import codec

from .base import Transport


class InProcessTransport(Transport):
    """Delivers within one process.  With ``encode=True`` every envelope goes
    through the msgpack codec, as it would on the wire."""

    def __init__(self, *, encode: bool = False) -> None:
        self.now = 0
        self.encode = encode
        self._later: dict[int, list[tuple[int, int, int, int, object]]] = {}
        self._count = 0

    def send(self, src: int, stamp: int, dest: int, face_in: int, env: tuple, due: int) -> None:
        payload: object = codec.encode(env) if self.encode else env
        if due <= self.now:
            if self.encode:
                env = codec.decode(payload)  # type: ignore[arg-type]
            self.deliver(src, stamp, dest, face_in, env)
            return
        bucket = self._later.get(due)
        if bucket is None:
            self._later[due] = bucket = []
        bucket.append((src, stamp, dest, face_in, payload))
        self._count += 1

    def release(self, now: int) -> None:
        self.now = now
        if not self._later:
            return
        for due in sorted(d for d in self._later if d <= now):
            bucket = self._later.pop(due)
            self._count -= len(bucket)
            deliver = self.deliver
            if self.encode:
                for src, stamp, dest, face, payload in bucket:
                    deliver(src, stamp, dest, face, codec.decode(payload))  # type: ignore[arg-type]
            else:
                for src, stamp, dest, face, env in bucket:
                    deliver(src, stamp, dest, face, env)  # type: ignore[arg-type]

    @property
    def in_flight(self) -> int:
        return self._count
