"""The serial model (the paper's): a random permutation of the modules, fixed
from the seed; in every iteration each module takes one turn in that order and
its move is applied at once.  A message lands in the recipient's mailbox when
it is sent, so a recipient later in the order reads it in the same iteration.

Idle modules (nothing received, nothing asked, nothing sensed) are skipped:
their turn would do nothing, so skipping them changes no outcome.
"""

from __future__ import annotations

from heapq import heapify, heappop, heappush

from ..authority import Move
from ..random_streams import stream
from .actor import DENIED, Module
from .base import Runtime


class SerialRuntime(Runtime):
    model = "serial"
    latency = 0

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        order = list(range(len(self.modules)))
        stream(self.seed, "schedule/permutation").shuffle(order)
        self.by_rank = [self.modules[i] for i in order]
        for rank, m in enumerate(self.by_rank):
            m.rank = rank
        self._cur: list[int] = []  # heap of ranks still to run in this iteration
        self._next: list[int] = []  # ranks for the next iteration
        self._rank = len(self.modules)  # rank of the module taking its turn
        self._timers: dict[int, list[Module]] = {}

    def wake(self, m: Module) -> None:
        t = self.t
        if m.rank > self._rank:  # its turn in this iteration is still to come
            if m.queued == t:
                return
            if m.until <= t:
                m.queued = t
                heappush(self._cur, m.rank)
                return
        if m.queued != t + 1 and m.until <= t + 1:  # (a paused module waits for its timer)
            m.queued = t + 1
            self._next.append(m.rank)

    def pause(self, m: Module, steps: int) -> None:
        m.until = self.t + steps
        self._timers.setdefault(m.until, []).append(m)

    def request_move(self, m: Module, face: int, kind: str, b: int | None) -> str | None:
        duration = self.policy.move_duration() if self.policy is not None else 1
        why = self.authority.request(m.id, face, kind, b, duration)
        if why is not None:
            m.moved = DENIED
        return why

    async def advance(self) -> list[Move]:
        return self.step()

    def step(self) -> list[Move]:
        self.t = t = self.t + 1
        self._rank = -1
        cur = self._next
        self._next = []
        for r in cur:
            self.by_rank[r].queued = t
        heapify(cur)
        self._cur = cur
        self.authority.begin_step(t)
        self.transport.release(t)
        for m in self._timers.pop(t, ()):
            self.wake(m)
        by_rank = self.by_rank
        while cur:
            r = heappop(cur)
            self._rank = r
            self.turn(by_rank[r])
        self._rank = len(self.modules)
        self.authority.end_step(t)
        return self.authority.moves
