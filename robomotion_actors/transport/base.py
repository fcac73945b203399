"""The transport interface: how envelopes travel between modules.

The runtime resolves the physical link (which module touches the sender's face)
and hands the transport ``(src, stamp, dest, face_in, envelope, due)``; the
transport delivers it at step ``due`` or later through the ``deliver`` callback,
which drops it if the link it was sent over broke meanwhile: the sender moved
since (``stamp`` is its move count at sending) or the two no longer touch.
A transport for several hosts (Zenoh) batches the envelopes per destination
host into msgpack frames and sends them on ``flush()``, once a round.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

Deliver = Callable[[int, int, int, int, tuple], None]


class Transport(ABC):
    """Carries envelopes; the fault policy sits in front of it, in the runtime."""

    now: int = 0

    n_modules: int | None = None

    def bind(self, deliver: Deliver) -> None:
        """Install the callback that puts an envelope in a module's mailbox."""
        self.deliver = deliver

    def attach(self, n_modules: int) -> None:
        """Be told how many modules the run has: frames from or for any other module
        are dropped and counted (``protocols.ingress``), never handed to ``deliver``."""
        self.n_modules = n_modules

    @abstractmethod
    def send(self, src: int, stamp: int, dest: int, face_in: int, env: tuple, due: int) -> None:
        """Carry ``env`` from module ``src`` to module ``dest``, arriving on its face
        ``face_in`` at step ``due`` (at once when ``due <= now``)."""

    @abstractmethod
    def release(self, now: int) -> None:
        """Deliver everything due at or before step ``now``."""

    def flush(self) -> None:  # noqa: B027 - optional hook; in-process has nothing to flush
        """End of a round: push out anything batched (nothing to do in-process)."""

    @property
    @abstractmethod
    def in_flight(self) -> int:
        """Envelopes accepted but not yet delivered."""

    def close(self) -> None:  # noqa: B027 - optional hook; in-process holds no resources
        """Release resources (network sessions)."""
