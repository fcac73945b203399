"""``robomotion control`` over Zenoh: the external controller's requests, sent live to
the authority of a wall-clock run by a process of its own on the fabric.

The controller itself lives beside the authority (``runs/controller.py``); what travels
is the request, one sealed ``CONTROL`` frame to ``robomotion/<run>/authority`` from the
process named ``control``, under the run's key (so a frame from another run, or forged,
is dropped and counted like any other).  The authority hands it to
``Controller.request``, which broadcasts it at the end of that step.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from ..transport.zenoh import CONTROL, FabricError
from .authority import AUTHORITY, CONTROLLER
from .fabric import Node


class RequestSender:
    """Send ``request`` ``times`` times to the authority of run ``run``: the first
    ``after`` seconds after the authority is reachable and the processes named in
    ``wait_for`` (the hosts, when the run is just starting) are alive, then every
    ``every`` seconds.
    :meth:`start` runs it in a thread; :meth:`stop` ends it (and closes its session)
    on every path; ``error`` holds a failure, ``sent`` the wall times of the requests."""

    def __init__(
        self,
        conf: Any,
        run: str,
        key: bytes,
        request: str,
        *,
        after: float,
        every: float,
        times: int,
        join_timeout: float = 10.0,
        wait_for: tuple[str, ...] = (),
    ) -> None:
        self.wait_for = wait_for
        self.conf = conf
        self.run = run
        self.key = key
        self.request = request
        self.after = after
        self.every = every
        self.times = times
        self.join_timeout = join_timeout
        self.sent: list[float] = []
        self.error: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="robomotion-control", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=15)

    def wait(self, timeout: float | None = None) -> bool:
        """Until every request is sent (or it failed); ``True`` if it finished."""
        if self._thread is not None:
            self._thread.join(timeout)
            return not self._thread.is_alive()
        return True

    def _run(self) -> None:
        try:
            self.send_all()
        except FabricError as e:
            self.error = str(e)

    def send_all(self) -> None:
        node = Node(self.conf, self.run, CONTROLLER, self.key)
        try:
            deadline = time.monotonic() + self.join_timeout
            while not (node.reachable([AUTHORITY]) and node.seen_alive.issuperset(self.wait_for)):
                if time.monotonic() > deadline:
                    raise FabricError(
                        f"control: no authority of run {self.run} within {self.join_timeout:g} s"
                    )
                if self._stop.wait(0.01):
                    return
            t0 = time.monotonic()
            for i in range(self.times):
                when = t0 + self.after + i * self.every
                if self._stop.wait(max(0.0, when - time.monotonic())):
                    return
                node.send(AUTHORITY, CONTROL, (self.request,))
                self.sent.append(time.monotonic() - t0)
            time.sleep(0.05)  # a put just before a close may be lost
        finally:
            node.close()
