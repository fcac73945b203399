"""The asynchronous model over Zenoh, in wall-clock time: not reproducible, by nature.

Hosts run freely on their own clocks (the wall-clock runtime's events, for their
own modules); a message to another host's module goes out in the next batch and
lands when it arrives.  A move request is a question to the authority through
the question-reply layer (``protocols.qr``): each asking module has an
:class:`~protocols.qr.Endpoint` towards the authority, whose question (the view
it was asked on, the face, the kind of move, ``b``) goes out in the host's next
``ASK`` frame and is repeated every ``retry_every`` steps until its reply comes
back in an ``ANSWER`` frame, matched by correlation id; the authority answers
each module through an endpoint of its own (:class:`MoveDesk`), so a repeated
question gets the same reply and is judged once.  The role hears ``None``
(asked) at once and the outcome at a later turn through ``on_moved``: a refusal
as soon as its reply arrives, a granted move when the authority's step that
applied it is replayed.  The authority steps on its own wall clock: in each step
it judges the questions as they come, and at the end of the step it sends every
host the step's events (``GO``: begin, granted and denied moves, end), which
each host replays on its replica in that order.  The authority alone writes
positions, and judges each move on the world as it is, so the trace is legal;
the monitors check every step.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

from protocols.messages import QUESTION
from protocols.qr import Endpoint, dispatch

from ..physics.authority import BUSY, RESERVED, Authority
from ..physics.lattice import BITS, DELTA
from ..runs.controller import ControlError
from ..runtime import ABORTED, DENIED, WallClockRuntime
from ..transport.zenoh import (
    ANSWER,
    ASK,
    BYE,
    CONTROL,
    FINAL,
    GO,
    MAIL,
    STOP,
    FabricError,
    FrameError,
    pack_mail,
    unpack_mail,
)
from .authority import AUTHORITY, CONTROLLER, FabricRuntime, host_name
from .shard import run_counters, shard_of

BEGIN, END, CAST, HEAL = -1, -2, -3, -4  # markers in a step's events
STALE_VIEW = "stale view: the neighbourhood changed since the host saw it"
# A module's questions to the authority: on a "face" of their own (not a lattice face,
# nor the controller's 6), of one kind, with the body (view, face, kind of move, b or -1).
AUTHORITY_FACE = 7
MOVE = 1
MOVE_KINDS = ("slide", "push", "pull", "convex")
REFUSED, GRANTED = 0, 1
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
        self.mine = frozenset(self.local)
        self.out: list[list] = [[] for _ in range(n_hosts)]
        self.asking: dict[int, Endpoint] = {}  # module -> its endpoint, while it awaits a reply
        self._eps: dict[int, Endpoint] = {}  # module -> its endpoint towards the authority
        self.questions_sent = 0  # question envelopes sent (repeats included)
        self.replies = 0  # replies matched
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
        ep = self._eps.get(m.id)
        if ep is None:
            self._eps[m.id] = ep = Endpoint(m.id)
        body = (self.view, face, MOVE_KINDS.index(kind), -1 if b is None else b)
        ep.ask(AUTHORITY_FACE, MOVE, body)
        self.asking[m.id] = ep
        return None

    def due_questions(self) -> list[tuple[int, tuple]]:
        """``(module, question)`` for every question due now: new ones, and the ones
        unanswered for ``retry_every`` steps (the question-reply layer's retransmission)."""
        out = []
        t, every = self.t, self.retry_every
        for mid, ep in self.asking.items():
            for _face, env in ep.due(t, every):
                out.append((mid, env))
        self.questions_sent += len(out)
        return out

    def reply(self, mid: int, env: tuple) -> None:
        """The authority's reply to module ``mid``'s question: a refusal is told to the
        module now; a grant waits for the replay of the step that applies the move.
        A repeated or stale reply matches nothing and is dropped."""
        ep = self.asking.get(mid)
        if ep is None:
            return
        body = ep.match_reply(AUTHORITY_FACE, env)
        if body is None:
            return
        del self.asking[mid]
        self.replies += 1
        if body[0] != GRANTED:
            self.authority.asked.pop(mid, None)
            self._notify(mid, DENIED)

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
                elif ev[0] == HEAL:
                    self.heal()
                elif ev[0] == CAST:
                    _, kind, body, targets = ev
                    mine = self.local if targets is None else [m for m in targets if m in self.mine]
                    self.broadcast(mine, kind, body)
                else:
                    # (A denial reached its module with its reply; the replica replays it
                    # all the same, to judge each grant on the world the authority had.)
                    mid, face, kind, b, duration, denied = ev
                    if not denied:
                        a.asked.pop(mid, None)
                    why = a.request(mid, face, kind, b, duration, deferred=True)
                    if (why is not None) != bool(denied):
                        raise FabricError(f"host {self.shard + 1}: replica diverged (module {mid})")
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
            elif sender == AUTHORITY and kind == ANSWER:
                try:
                    for mid, env in payload[0]:
                        rt.reply(mid, env)
                except (TypeError, ValueError, IndexError, KeyError):
                    node.sealer.rejected["malformed"] += 1
            elif sender == AUTHORITY and kind == GO:
                rt.replay(payload[1])
            elif sender == AUTHORITY and kind == STOP:
                self.stopped = True
                raise _Stopped
        for i, letters in enumerate(rt.out):
            if letters:
                rt.out[i] = []
                node.send(host_name(i), MAIL, (rt.t, pack_mail(letters)))
        questions = rt.due_questions() if rt.asking else []
        if questions or rt.role_changes or rt.controller_inbox:
            changes, rt.role_changes = rt.role_changes, []
            told, rt.controller_inbox = rt.controller_inbox, []
            node.send(AUTHORITY, ASK, (questions, changes, told))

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


class MoveDesk:
    """Where the authority answers the modules' move questions: one
    :class:`~protocols.qr.Endpoint` per module that asked, through which
    :func:`~protocols.qr.dispatch` judges a new question once (as the role of the
    responder, :meth:`on_question`) and answers a repeated one (same correlation
    id) from the reply it remembers, without judging it again."""

    def __init__(self, fabric: WallFabricRuntime) -> None:
        self.fabric = fabric
        self.eps: dict[int, Endpoint] = {}
        self.judged = 0
        self.repeated = 0
        self._replies: list = []
        self._mid = -1

    def answer(self, host: int, questions: Any) -> list:
        """The replies to one ``ASK`` frame's questions from host index ``host``;
        :class:`FrameError` if a question is malformed or not one of its modules'."""
        if type(questions) is not tuple:
            raise FrameError("malformed", "questions are [[module, envelope], ...]")
        host_of = self.fabric.host_of
        self._replies = replies = []
        for q in questions:
            if type(q) is not tuple or len(q) != 2 or type(q[0]) is not int:
                raise FrameError("malformed", "a question is [module, envelope]")
            mid, env = q
            if not 0 <= mid < len(host_of) or host_of[mid] != host:
                raise FrameError("malformed", "a question for a module of another host")
            if type(env) is not tuple or len(env) != 4 or env[0] != QUESTION:
                raise FrameError("malformed", "a question envelope is [1, kind, corr, body]")
            ep = self.eps.get(mid)
            if ep is None:
                self.eps[mid] = ep = Endpoint(mid)
            if ep.cached_reply(AUTHORITY_FACE, env) is not None:
                self.repeated += 1
            self._mid = mid
            dispatch(ep, self, mid, AUTHORITY_FACE, env, self._send)
        return replies

    def _send(self, face: int, env: tuple) -> None:
        self._replies.append((self._mid, env))

    # -- the responder's role, for dispatch ------------------------------------------------
    def on_question(self, mid: int, face: int, kind: int, body: tuple) -> tuple | None:
        if kind != MOVE or len(body) != 4 or not all(type(v) is int for v in body):
            raise FrameError("malformed", "a move question is [view, face, kind, b]")
        view, move_face, k, b = body
        if not (0 <= move_face < 6 and 0 <= k < len(MOVE_KINDS) and -1 <= b < 6):
            raise FrameError("malformed", "a move question's face, kind or b is out of range")
        self.judged += 1
        granted = self.fabric.judge(mid, view, move_face, MOVE_KINDS[k], b)
        return (GRANTED,) if granted else (REFUSED,)

    def on_tell(self, mid, face, kind, body) -> None:
        raise FrameError("malformed", "the authority is told nothing")

    def on_reply(self, mid, face, kind, body) -> None:  # never: the desk asks nothing
        raise FrameError("malformed", "the authority asked nothing")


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
        self.host_of = shard_of(self.world.pos, len(self.hosts))
        self.desk = MoveDesk(self)

    def heal(self) -> None:
        FabricRuntime.heal(self)
        self.policy = None

    def _control(self, payload: Any) -> None:
        """A live request from ``robomotion control`` (a process of its own on the
        fabric, sealed under the run's key): queued with the controller, which sends it
        at the end of this step; one it cannot send is counted and said why."""
        got = self.control_requests
        if type(payload) is not tuple or len(payload) != 1 or type(payload[0]) is not str:
            self.node.sealer.rejected["malformed"] += 1
            return
        try:
            self.controller.request(payload[0])
            got["queued"] += 1
        except ControlError as e:
            got["refused"].append(str(e)[:200])

    def judge(self, mid: int, view: int, face: int, kind: str, b: int) -> bool:
        """Grant or deny module ``mid``'s move, asked on the host's view of step
        ``view``; a grant is applied at the end of this step (or later, if slow)."""
        a = self.authority
        if self._stale(mid, view):
            a.denied[STALE_VIEW] += 1
            return False
        policy = self.policy
        duration = policy.move_duration(mid) if policy is not None else 1
        return a.request(mid, face, kind, None if b < 0 else b, duration, deferred=True) is None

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
        casts, self._casts = self._casts, []
        a.log = [(BEGIN, t), *((CAST, k, body, targets) for k, body, targets in casts)]
        if self._heal:
            self._heal = False
            a.log.append((HEAL,))
        changes: list = []
        end = self._t0 + t * self.seconds_per_step
        node = self.node
        while True:
            left = end - time.monotonic()
            frame = node.recv(timeout=max(left, 0.0)) if left > 0 else node.recv(timeout=0)
            if frame is None:
                if left <= 0:
                    break
                continue
            sender, kind, payload = frame
            if kind == CONTROL and sender == CONTROLLER:
                self._control(payload)
                continue
            if kind != ASK or sender not in self._counts:
                continue
            try:
                questions, roles, told = payload
                replies = self.desk.answer(self.hosts.index(sender), questions)
                roles = [(int(mid), str(name)) for mid, name in roles]
                told = [(int(mid), int(k), tuple(int(v) for v in body)) for mid, k, body in told]
            except FrameError as e:
                node.sealer.rejected[e.reason] += 1
                continue
            except (TypeError, ValueError):
                node.sealer.rejected["malformed"] += 1
                continue
            if replies:
                node.send(sender, ANSWER, (replies,))
            changes += roles
            self.controller_inbox += told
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

    def figures(self) -> dict[str, Any]:
        """The question-reply layer's figures: questions judged, repeats answered
        from the remembered reply, and what the hosts sent and matched."""
        finals = self._finals or {}
        return {
            "move_questions": {
                "judged": self.desk.judged,
                "answered_again": self.desk.repeated,
                "sent_by_hosts": sum(int(f.get("questions_sent", 0)) for f in finals.values()),
                "replies_matched": sum(int(f.get("replies", 0)) for f in finals.values()),
            },
            "live_control_requests": self.control_requests,
        }

    def stop(self) -> dict[str, Any]:
        if self._finals is None:
            self.counters()
        for h in self.hosts:
            self.node.send(h, BYE, (self.t,))
        return self._finals  # type: ignore[return-value]
