"""One process's place on the Zenoh fabric: a session and everything declared on
it, owned by one object that closes it all on every path.

A :class:`Node` has one subscriber (its inbox key, a FIFO channel drained by
the caller), a publisher per peer (congestion control BLOCK, reliable), a
liveliness token, and a liveliness subscriber that turns the disappearance of
a process it depends on into a :class:`FabricError` at the next receive.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from ..transport.zenoh import (
    FabricError,
    FrameError,
    Sealer,
    alive_key,
    key,
    open_session,
)

_WAKE = b"\x00"  # put to one's own inbox to wake a blocked receive (not a frame)


class Node:
    """A session on the fabric as process ``name`` of run ``run``."""

    def __init__(self, conf: Any, run: str, name: str, secret: bytes, describe=None) -> None:
        import zenoh

        self._zenoh = zenoh
        self.run = run
        self.name = name
        self.sealer = Sealer(secret, run, name)
        self.describe = describe or (lambda who: who)  # "h1" -> "host 2/3", for messages
        self.watched: set[str] = set()
        self.dead: list[str] = []
        self.seen_alive: set[str] = set()
        self.gone: set[str] = set()
        self._lock = threading.Lock()
        self._wakes = 0
        self._pubs: dict[str, Any] = {}
        self.session = open_session(conf)
        try:
            self.inbox = self.session.declare_subscriber(
                key(run, name), zenoh.handlers.FifoChannel(1 << 16)
            )
            self.token = self.session.liveliness().declare_token(alive_key(run, name))
            self.alive = self.session.liveliness().declare_subscriber(
                alive_key(run), self._on_liveliness, history=True
            )
        except BaseException:
            self.session.close()
            raise

    # -- life and death of the others ------------------------------------------------------
    def _on_liveliness(self, sample: Any) -> None:
        who = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._lock:
            if sample.kind == self._zenoh.SampleKind.PUT:
                self.seen_alive.add(who)
                return
            self.seen_alive.discard(who)
            self.gone.add(who)
            if who not in self.watched:
                return
            self.dead.append(who)
            self._wakes += 1
        self._wake()

    def _wake(self) -> None:
        # Behind whatever the dead process sent before it died, in our own inbox:
        # its last frames are still handled, then the receive fails.
        try:
            self.session.put(key(self.run, self.name), _WAKE)
        except Exception:  # the session is closing: nobody waits any more
            pass

    def watch(self, *names: str) -> None:
        """Fail a receive once one of ``names`` disappears (or if it already has)."""
        with self._lock:
            self.watched.update(names)
            late = [n for n in names if n in self.gone and n not in self.dead]
            self.dead += late
            self._wakes += len(late)
        for _ in late:
            self._wake()

    def unwatch(self, name: str) -> None:
        """``name`` may now leave (it said goodbye)."""
        with self._lock:
            self.watched.discard(name)
            if name in self.dead:
                self.dead.remove(name)

    def check_alive(self) -> None:
        if self.dead:
            raise FabricError(f"{self.describe(self.dead[0])} died (its zenoh session is gone)")

    # -- sending ---------------------------------------------------------------------------
    def publisher(self, name: str) -> Any:
        pub = self._pubs.get(name)
        if pub is None:
            z = self._zenoh
            pub = self.session.declare_publisher(
                key(self.run, name),
                congestion_control=z.CongestionControl.BLOCK,
                reliability=z.Reliability.RELIABLE,
            )
            self._pubs[name] = pub
        return pub

    def send(self, name: str, kind: int, payload: Any) -> None:
        self.publisher(name).put(self.sealer.seal(kind, payload))

    def reachable(self, names: list[str]) -> bool:
        """Does every one of ``names`` have its inbox subscribed where we can reach it?"""
        return all(self.publisher(n).matching_status.matching for n in names)

    # -- receiving -------------------------------------------------------------------------
    def recv(self, timeout: float | None = None) -> tuple[str, int, Any] | None:
        """The next valid frame ``(sender, kind, payload)``; ``None`` at the timeout.
        Invalid frames are counted and skipped; :class:`FabricError` if a watched
        process died."""
        deadline = None if timeout is None else time.monotonic() + timeout
        inbox = self.inbox
        while True:
            if deadline is None:
                sample = inbox.recv()
            else:
                sample = inbox.try_recv()
                if sample is None:
                    if time.monotonic() >= deadline:
                        return None
                    time.sleep(0.002)
                    continue
            data = sample.payload.to_bytes()
            if data == _WAKE and self._wakes:
                with self._lock:
                    self._wakes -= 1
                self.check_alive()
                continue
            try:
                return self.sealer.open(data)
            except FrameError:
                continue

    # -- closing ---------------------------------------------------------------------------
    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        session = self.session
        if session is None:
            return
        self.session = None
        for obj in (self.alive, self.token, self.inbox, *self._pubs.values()):
            try:
                obj.undeclare()
            except Exception:  # already gone with a broken session
                pass
        try:
            session.close()
        except Exception:
            pass

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
