"""The asynchronous model: no global rounds.

Each module acts on its own clock (a period near one time unit, fixed per module
from the seed, and a random phase); messages take a latency drawn from a
distribution; a granted move takes effect at the end of the step in which its
duration runs out.  In virtual time this is a discrete-event simulation, with
events kept in a heap keyed ``(time, sequence)`` so equal-time events always come
out in the same order.  A turn due at the present instant (a module woken by a
message, say) skips the heap: it waits in a first-in first-out queue, which
gives exactly the heap's order (it runs before any later event and after any
event of the same instant scheduled before it) at a fraction of the cost.
:class:`WallClockRuntime` runs the same events against
the asyncio loop's clock.

Time step ``t`` is the virtual interval ``(t - 1, t]``; the invariants are
checked on the configuration at the end of each step.
"""

from __future__ import annotations

import asyncio
from collections import deque
from heapq import heappop, heappush

from ..physics.authority import Move
from ..random_streams import stream
from .actor import DENIED, Module
from .base import Runtime

TURN, MESSAGE = 0, 1


class AsynchronousRuntime(Runtime):
    model = "asynchronous"
    latency = 0
    realtime = False  # virtual time: events never wait for the clock

    def __init__(
        self,
        *args,
        latency: tuple[float, float] = (0.05, 0.5),
        period_jitter: float = 0.1,
        **kwargs,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.lat_lo, self.lat_hi = latency
        rng = stream(self.seed, "schedule/clocks")
        n = len(self.modules)
        self._period = [1.0 + period_jitter * (2.0 * rng.random() - 1.0) for _ in range(n)]
        self._next_ok = [rng.random() for _ in range(n)]  # earliest time of the next turn
        self._scheduled = bytearray(n)
        self._lat = stream(self.seed, "schedule/latency")
        self._heap: list[tuple] = []
        self._now_turns: deque[tuple[int, int]] = deque()  # (sequence, module) due at ``now``
        self._seq = -1  # sequence number of the latest event scheduled (ties in time)
        self.now = 0.0
        self.last_event = 0.0  # the time of the latest event handled

    # -- clock ------------------------------------------------------------------------
    async def _wait_until(self, when: float) -> None:
        """Virtual time: nothing to wait for."""

    # -- scheduling -------------------------------------------------------------------
    def wake(self, m: Module) -> None:
        mid = m.id
        scheduled = self._scheduled
        if scheduled[mid]:
            return
        scheduled[mid] = 1
        when = self._next_ok[mid]
        now = self.now
        self._seq += 1
        if when <= now and m.until <= now:
            self._now_turns.append((self._seq, mid))
            return
        if when < now:
            when = now
        if when < m.until:
            when = float(m.until)
        heappush(self._heap, (when, self._seq, TURN, mid))

    def wake_later(self, m: Module) -> None:
        self.wake(m)

    @property
    def events_left(self) -> int:
        """Turns and messages still scheduled."""
        return len(self._heap) + len(self._now_turns)

    def pause(self, m: Module, steps: int) -> None:
        m.until = self.t + steps
        self.wake(m)

    def request_move(self, m: Module, face: int, kind: str, b: int | None) -> str | None:
        duration = self.policy.move_duration(m.id) if self.policy is not None else 1
        why = self.authority.request(m.id, face, kind, b, duration, deferred=True)
        if why is not None:
            m.moved = DENIED
        return why

    # -- the transport's view of time -------------------------------------------------
    def _post(
        self, src: int, stamp: int, dest: int, face_in: int, env: tuple, extra: int
    ) -> None:
        lat = self.lat_lo + (self.lat_hi - self.lat_lo) * self._lat.random()
        self._seq += 1
        heappush(
            self._heap,
            (self.now + lat + extra, self._seq, MESSAGE, src, stamp, dest, face_in, env),
        )

    async def advance(self) -> list[Move]:
        self.t = t = self.t + 1
        authority = self.authority
        authority.begin_step(t)
        limit = float(t)
        event = self._run(limit)
        while event is not None:  # (wall-clock time only) wait for the event's time
            await self._wait_until(event[0])
            self._handle(event)
            event = self._run(limit)
        self.now = limit
        authority.end_step(t)
        return authority.moves

    def _run(self, limit: float) -> tuple | None:
        """Handle the events due up to ``limit``, in order.  In virtual time all of
        them (returns ``None``); in wall-clock time, return the next event from
        the heap instead of handling it, for :meth:`advance` to wait for its time."""
        heap = self._heap
        fifo = self._now_turns
        modules = self.modules
        realtime = self.realtime
        scheduled, next_ok, period = self._scheduled, self._next_ok, self._period
        while True:
            if fifo:
                # A turn due now, unless the heap holds an event of this same
                # instant that was scheduled before it.
                if not heap or heap[0][0] != self.now or heap[0][1] > fifo[0][0]:
                    mid = fifo.popleft()[1]
                    scheduled[mid] = 0
                    next_ok[mid] = self.now + period[mid]
                    self.turn(modules[mid])
                    continue
            elif not heap or heap[0][0] > limit:
                return None
            event = heappop(heap)
            if realtime:
                return event
            self._handle(event)

    def _handle(self, event: tuple) -> None:
        """One event popped from the heap: a turn, or a message (whose receiver
        then gets a turn, at once if nothing else is due now)."""
        when = event[0]
        self.now = self.last_event = when
        if event[2] == TURN:
            mid = event[3]
            self._scheduled[mid] = 0
            self._next_ok[mid] = when + self._period[mid]
            self.turn(self.modules[mid])
            return
        m = self.accept(event[3], event[4], event[5], event[6], event[7])
        if m is not None:
            self.wake(m)


class WallClockRuntime(AsynchronousRuntime):
    """The asynchronous model on the asyncio loop's clock: one time step lasts
    ``seconds_per_step`` of wall time.  Not reproducible, by nature."""

    model = "asynchronous-wallclock"
    realtime = True

    def __init__(self, *args, seconds_per_step: float = 0.01, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.seconds_per_step = seconds_per_step
        self._t0: float | None = None

    async def _wait_until(self, when: float) -> None:
        loop = asyncio.get_running_loop()
        if self._t0 is None:
            self._t0 = loop.time()
        delay = self._t0 + when * self.seconds_per_step - loop.time()
        if delay > 0:
            await asyncio.sleep(delay)
