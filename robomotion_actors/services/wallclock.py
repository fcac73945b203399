"""The asynchronous model over Zenoh, in wall-clock time: not reproducible, by nature.

Hosts run freely on their own clocks (the wall-clock runtime's events, for their
own modules); a message to another host's module goes out in the next batch and
lands when it arrives.  A move request is a question to the authority (``ASK``):
the role hears ``None`` (asked) at once and the outcome at a later turn through
``on_moved``, as in the synchronous model.  The authority steps on its own wall
clock: in each step it judges the questions as they come, and at the end of the
step it sends every host the step's events (``GO``: begin, decisions, end),
which each host replays on its replica in that order.  The authority alone
writes positions, and judges each move on the world as it is, so the trace is
legal; the monitors check every step.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

from ..physics.authority import BUSY, RESERVED, Authority
from ..physics.lattice import BITS, DELTA
from ..runtime import ABORTED, DENIED, WallClockRuntime
from ..transport.zenoh import (
    ASK,
    BYE,
    FINAL,
    GO,
    MAIL,
    STOP,
    FabricError,
    FrameError,
    pack_mail,
    unpack_mail,
)
from .authority import AUTHORITY, FabricRuntime, host_name
from .shard import run_counters, shard_of

BEGIN, END, STALE = -1, -2, -3  # markers in a step's events
STALE_VIEW = "stale view: the neighbourhood changed since the host saw it"
# Cells within distance 2 (each axis) of a module: all that its sensing and its
# moves read.  A move judged on an older view of them than the authority's is denied.
_NEAR = tuple(
    dx + dy * (1 << BITS) + dz * (1 << 2 * BITS)
    for dx in range(-2, 3)
    for dy in range(-2, 3)
    for dz in range(-2, 3)
)


class ReplicaAuthority(Authority):
    """A host's replica of the authority.  Between a local module's question and
    the authority's answer, the module counts as busy and its target as reserved
    for the modules of this host (as the authority would have them at once)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.asked: dict[int, int] = {}  # module -> the cell it asked to move to
        self.replaying = False

    def check(self, mid, face, kind="slide", b=None):
        why = super().check(mid, face, kind, b)
        if why is not None or self.replaying or not self.asked:
            return why
        if mid in self.asked:
            return BUSY
        c = self.world.pos[mid]
        step = DELTA[face]
        if kind == "push":
            target = c + 2 * step
        elif kind == "convex":
            target = c + step + DELTA[b]
        else:
            target = c + step
        return RESERVED if target in self.asked.values() else None


class ShardWallClock(WallClockRuntime):
    """The wall-clock asynchronous runtime of one host: turns for its own modules,
    remote messages batched out, move requests asked of the authority."""

    def __init__(self, *args, shard: int, n_hosts: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        world = args[0]
        self.shard = shard
        self.host_of = shard_of(world.pos, n_hosts)
        self.local = [mid for mid in range(world.n) if self.host_of[mid] == shard]
        self.out: list[list] = [[] for _ in range(n_hosts)]
        self.asks: list[tuple] = []
        self.poll = None  # the host's: drain the inbox, send what waits
        self.view = 0  # the latest step of the authority replayed here
        old = self.authority
        a = ReplicaAuthority(world, convex_transitions=old.convex)
        a.on_move = self._on_move
        a.on_abort = lambda mid: self._notify(mid, ABORTED)
        self.authority = a

    def wake(self, m) -> None:
        if self.host_of[m.id] == self.shard:
            WallClockRuntime.wake(self, m)

    def _post(self, src, stamp, dest, face_in, env, extra) -> None:
        h = self.host_of[dest]
        if h != self.shard:
            self.out[h].append((self.t, src, stamp, dest, face_in, env, self.t + 1))
            return
        WallClockRuntime._post(self, src, stamp, dest, face_in, env, extra)

    def request_move(self, m, face, kind, b):
        a = self.authority
        step = DELTA[face]
        c = self.world.pos[m.id]
        target = (
            c + 2 * step if kind == "push" else c + step + (DELTA[b] if kind == "convex" else 0)
        )
        a.asked[m.id] = target
        self.asks.append((m.id, face, kind, b))
        return None

    def start_local(self) -> None:
        ctx = self.ctx
        for mid in self.local:
            ctx._m = self.modules[mid]
            self.modules[mid].role.on_start(ctx)
        for mid in self.local:
            self.wake(self.modules[mid])

    async def _wait_until(self, when: float) -> None:
        loop = asyncio.get_running_loop()
        if self._t0 is None:
            self._t0 = loop.time()
        while True:
            self.poll()  # type: ignore[misc]
            delay = self._t0 + when * self.seconds_per_step - loop.time()
            if delay <= 0:
                return
            await asyncio.sleep(min(delay, 0.001))

    async def advance(self):
        """One step of this host's own clock (the authority keeps the trace's)."""
        self.t = t = self.t + 1
        limit = float(t)
        event = self._run(limit)
        while event is not None:
            await self._wait_until(event[0])
            self._handle(event)
            event = self._run(limit)
        self.now = limit
        await self._wait_until(limit)

    def replay(self, events: list) -> None:
        """The authority's events of one step, in its order, on the replica."""
        a = self.authority
        a.replaying = True
        try:
            for ev in events:
                if ev[0] == BEGIN:
                    a.begin_step(ev[1])
                elif ev[0] == END:
                    a.end_step(ev[1])
                    self.view = ev[1]
                elif ev[0] == STALE:
                    a.asked.pop(ev[1], None)
                    if self.host_of[ev[1]] == self.shard:
                        self._notify(ev[1], DENIED)
                else:
                    mid, face, kind, b, duration, denied = ev
                    a.asked.pop(mid, None)
                    why = a.request(mid, face, kind, b, duration, deferred=True)
                    if (why is not None) != bool(denied):
                        raise FabricError(f"host {self.shard + 1}: replica diverged (module {mid})")
                    if denied and self.host_of[mid] == self.shard:
                        self._notify(mid, DENIED)
        finally:
            a.replaying = False

    def receive(self, letters: list) -> None:
        for _, src, stamp, dest, face, env, _ in letters:
            m = self.accept(src, stamp, dest, face, env)
            if m is not None:
                self.wake(m)


class WallHost:
    """Host ``shard`` of a wall-clock run: joins as a synchronous host does."""

    def __init__(self, host: Any) -> None:
        self.host = host  # the joined services.host.Host (node, shard, peers)
        self.stopped = False

    def build(self, s: Any) -> ShardWallClock:
        from ..physics.world import World

        layout = s.world.layout(s.algorithm)
        h = self.host
        rt = ShardWallClock(
            World(layout.cells),
            layout.roles,
            shard=h.shard,
            n_hosts=h.n_hosts,
            seed=s.run.seed,
            faults=s.faults.to_faults(),
            convex_transitions=s.convex_transitions,
            **s.runtime.options("wallclock"),
        )
        rt.poll = self.poll
        return rt

    def poll(self) -> None:
        h = self.host
        node, rt = h.node, h.rt
        while True:
            frame = node.recv(timeout=0)
            if frame is None:
                break
            sender, kind, payload = frame
            if kind == MAIL and sender in h.peers:
                try:
                    rt.receive(unpack_mail(payload[1], len(rt.modules)))
                except (FrameError, TypeError, IndexError) as e:
                    reason = e.reason if isinstance(e, FrameError) else "malformed"
                    node.sealer.rejected[reason] += 1
            elif sender == AUTHORITY and kind == GO:
                rt.replay(payload[1])
            elif sender == AUTHORITY and kind == STOP:
                self.stopped = True
                raise _Stopped
        for i, letters in enumerate(rt.out):
            if letters:
                rt.out[i] = []
                node.send(host_name(i), MAIL, (rt.t, pack_mail(letters)))
        if rt.asks or rt.role_changes:
            asks, rt.asks = rt.asks, []
            changes, rt.role_changes = rt.role_changes, []
            node.send(AUTHORITY, ASK, (rt.view, asks, changes))

    async def run(self) -> None:
        rt = self.host.rt
        rt.start_local()
        rt.role_changes.clear()
        try:
            while True:
                await rt.advance()
        except _Stopped:
            pass


class _Stopped(Exception):
    """The authority said stop."""


class WallFabricRuntime(FabricRuntime):
    """The authority's view of a wall-clock run: steps on its own clock."""

    model = "asynchronous-wallclock"

    def __init__(self, *args, seconds_per_step: float, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.seconds_per_step = seconds_per_step
        self._t0: float | None = None
        self._finals: dict[str, Any] | None = None
        self.policy = self.core.policy
        self._changed_at: dict[int, int] = {}  # cell -> the latest step it changed in

    def _stale(self, mid: int, view: int) -> bool:
        """Did a cell near ``mid`` change after step ``view`` (what its host saw)?"""
        changed = self._changed_at
        if not changed:
            return False
        c = self.world.pos[mid]
        return any(changed.get(c + d, 0) > view for d in _NEAR)

    async def advance(self):
        started = time.perf_counter()
        if self._t0 is None:
            self._t0 = time.monotonic()
        t = self.t + 1
        a = self.authority
        a.begin_step(t)
        a.log = [(BEGIN, t)]
        changes: list = []
        end = self._t0 + t * self.seconds_per_step
        node = self.node
        policy = self.policy
        while True:
            left = end - time.monotonic()
            frame = node.recv(timeout=max(left, 0.0)) if left > 0 else node.recv(timeout=0)
            if frame is None:
                if left <= 0:
                    break
                continue
            sender, kind, payload = frame
            if kind != ASK or sender not in self._counts:
                continue
            view, asks, roles = payload
            for mid, face, kind_, b in asks:
                if self._stale(mid, view):
                    a.denied[STALE_VIEW] += 1
                    a.log.append((STALE, mid))
                    self.core._notify(mid, DENIED)
                    continue
                duration = policy.move_duration(mid) if policy is not None else 1
                a.request(mid, face, kind_, b, duration, deferred=True)
            changes += [tuple(c) for c in roles]
        a.end_step(t)
        a.log.append((END, t))
        for m in a.moves:
            for cell in (m.src, m.dst, 2 * m.dst - m.src, 2 * m.src - m.dst):
                self._changed_at[cell] = t
        for h in self.hosts:
            node.send(h, GO, (t, a.log, True))
        self.t = t
        self.core.t = t
        self.role_changes = changes
        self.round_seconds.append(time.perf_counter() - started)
        await asyncio.sleep(0)
        return a.moves

    def counters(self) -> dict[str, int]:
        if self._finals is None:
            for h in self.hosts:
                self.node.send(h, STOP, (self.t,))
            self._finals = {s: p[1] for s, p in self._gather_final().items()}
            for h, f in self._finals.items():
                self._counts[h] = f.get("counters", {})
        return run_counters(self._counts.values(), self.authority)

    def _gather_final(self) -> dict[str, Any]:
        got: dict[str, Any] = {}
        while len(got) < len(self.hosts):
            sender, kind, payload = self.node.recv()  # type: ignore[misc]
            if kind == FINAL and sender in self._counts:
                got[sender] = payload
                self.node.unwatch(sender)
        return got

    def stop(self) -> dict[str, Any]:
        if self._finals is None:
            self.counters()
        for h in self.hosts:
            self.node.send(h, BYE, (self.t,))
        return self._finals  # type: ignore[return-value]
