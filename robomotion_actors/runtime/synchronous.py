"""The synchronous model: bulk-synchronous rounds.

In round ``t`` every module reads what was sent in round ``t - 1`` and may ask
for one move.  Requests are collected, then the authority grants a set that is
legal when applied in some order: the requests are shuffled with the seeded
stream, then applied in passes, each pass retrying what an earlier move in the
round may have made possible (a module stepping into the cell its predecessor
just left).  The trace records the order of application.  This is the mode a
multi-host run reproduces exactly.
"""

from __future__ import annotations

from operator import itemgetter

from ..physics.authority import Move
from ..random_streams import stream
from .actor import DENIED, Module
from .base import Runtime

_by_module = itemgetter(0)


class SynchronousRuntime(Runtime):
    model = "synchronous"
    latency = 1

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._rng = stream(self.seed, "schedule/conflicts")
        self._awake: set[int] = set()  # modules with a turn in the next round
        self._requests: list[tuple[int, int, str, int | None]] = []
        self._timers: dict[int, list[Module]] = {}

    def wake(self, m: Module) -> None:
        if m.until <= self.t + 1:
            self._awake.add(m.id)

    def pause(self, m: Module, steps: int) -> None:
        m.until = self.t + steps
        self._timers.setdefault(m.until, []).append(m)

    def request_move(self, m: Module, face: int, kind: str, b: int | None) -> str | None:
        # Judged at the end of the round, against the moves granted before it.
        self._requests.append((m.id, face, kind, b))
        return None

    async def advance(self) -> list[Move]:
        return self.step()

    def step(self) -> list[Move]:
        self.t = t = self.t + 1
        self.authority.begin_step(t)
        self.transport.release(t)
        for m in self._timers.pop(t, ()):
            self._awake.add(m.id)
        awake, self._awake = sorted(self._awake), set()
        modules = self.modules
        for mid in awake:
            m = modules[mid]
            if m.until <= t:
                self.turn(m)
            else:
                self._awake.add(mid)
        self._resolve()
        self.authority.end_step(t)
        self.transport.flush()
        return self.authority.moves

    def _resolve(self) -> None:
        pending = self._requests
        if not pending:
            return
        self._requests = []
        # A canonical order before the seeded shuffle: by module id (in one
        # process the turns already come in that order; over several hosts the
        # requests arrive in any order), each module's requests in its own order.
        pending.sort(key=_by_module)
        self._rng.shuffle(pending)
        authority = self.authority
        policy = self.policy
        while pending:
            left = []
            for req in pending:
                mid, face, kind, b = req
                if authority.check(mid, face, kind, b) is None:
                    duration = policy.move_duration(mid) if policy is not None else 1
                    authority.request(mid, face, kind, b, duration)
                else:
                    left.append(req)
            if len(left) == len(pending):
                break
            pending = left
        for mid, face, kind, b in pending:
            authority.request(mid, face, kind, b)  # counted as denied, with its reason
            self._notify(mid, DENIED)
