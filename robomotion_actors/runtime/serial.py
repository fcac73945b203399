"""The serial model (the paper's): a random permutation of the modules, fixed
from the seed; in every iteration each module takes one turn in that order and
its move is applied at once.  A message lands in the recipient's mailbox when
it is sent, so a recipient later in the order reads it in the same iteration.

Idle modules (nothing received, nothing asked, nothing sensed) are skipped:
their turn would do nothing, so skipping them changes no outcome.
"""

from __future__ import annotations

from ..physics.authority import Move
from ..random_streams import stream
from .actor import DENIED, Module
from .base import Runtime

try:
    import cython

    COMPILED = cython.compiled
except ImportError:  # pure Python without Cython installed
    COMPILED = False


class SerialRuntime(Runtime):
    model = "serial"
    latency = 0

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        order = self._order
        del self._order
        self.by_rank = [self.modules[i] for i in order]
        for rank, m in enumerate(self.by_rank):
            m.rank = rank
        # One flag a rank: due in this iteration, and due in the next.  The
        # iteration scans the flags in rank order (a C-speed search for the next
        # set byte), so a module woken ahead of the current rank runs in it too.
        n = len(self.modules)
        self._due = bytearray(n)
        self._due_next = bytearray(n)
        self._rank = n  # rank of the module taking its turn
        self._timers: dict[int, list[Module]] = {}

    def allocation_order(self, n: int, seed: int) -> list[int]:
        # The turns' order (drawn here, before the modules are made, so that they
        # are made in it).
        order = list(range(n))
        stream(seed, "schedule/permutation").shuffle(order)
        self._order = order
        return order

    def wake(self, m: Module) -> None:
        r = m.rank
        if r > self._rank:  # its turn in this iteration is still to come
            if self._due[r]:
                return
            if m.until <= self.t:
                self._due[r] = 1
                return
        if m.until <= self.t + 1:  # (a paused module waits for its timer)
            self._due_next[r] = 1

    def pause(self, m: Module, steps: int) -> None:
        m.until = self.t + steps
        self._timers.setdefault(m.until, []).append(m)

    def request_move(self, m: Module, face: int, kind: str, b: int | None) -> str | None:
        duration = self.policy.move_duration(m.id) if self.policy is not None else 1
        why = self.authority.request(m.id, face, kind, b, duration)
        if why is not None:
            m.moved = DENIED
        return why

    async def advance(self) -> list[Move]:
        return self.step()

    def step(self) -> list[Move]:
        self.t = t = self.t + 1
        self._rank = -1
        # Every flag of the iteration just run was cleared as it ran.
        due = self._due_next
        self._due_next = self._due
        self._due = due
        self.authority.begin_step(t)
        self.transport.release(t)
        for m in self._timers.pop(t, ()):
            self.wake(m)
        by_rank = self.by_rank
        if COMPILED:  # (the same scan, in C over the flags' bytes)
            flags = due
            n = len(due)
            r = 0
            while True:
                while r < n and flags[r] == 0:
                    r += 1
                if r >= n:
                    break
                flags[r] = 0
                self._rank = r
                self.turn(by_rank[r])
                r += 1
        else:
            r = due.find(1)
            while r >= 0:
                due[r] = 0
                self._rank = r
                self.turn(by_rank[r])
                r = due.find(1, r + 1)
        self._rank = len(self.modules)
        self.authority.end_step(t)
        return self.authority.moves
