"""What every execution model shares: modules, the physical link layer, the
fault policy, mailboxes, turns and move notifications.

A scheduler subclass decides only *when* a module takes its turn, when a sent
envelope is due, and how a move request reaches the authority.
"""

from __future__ import annotations

from collections.abc import Sequence

from protocols.messages import Tag
from protocols.qr import Endpoint

from ..physics.authority import Authority, Move
from ..physics.lattice import DELTA, OPPOSITE
from ..physics.rules import PULL, PUSH
from ..physics.world import World
from ..transport import FaultPolicy, Faults, InProcessTransport, Transport
from .actor import ABORTED, MOVED, PULLED, PUSHED, Module, Role
from .context import Context

try:
    import cython

    COMPILED = cython.compiled
except ImportError:  # pure Python without Cython installed
    COMPILED = False

TELL = int(Tag.TELL)
QUESTION = int(Tag.QUESTION)
REPLY = int(Tag.REPLY)
CONTROLLER_FACE = 6  # where the external controller's broadcasts arrive (not a face)


class Runtime:
    """Drives module actors over a world owned by an :class:`Authority`."""

    model = "base"
    latency = 0  # steps from sending to the earliest delivery

    def __init__(
        self,
        world: World,
        roles: Sequence[Role],
        *,
        seed: int = 0,
        faults: Faults | None = None,
        transport: Transport | None = None,
        convex_transitions: bool = False,
        retry_every: int = 1,
    ) -> None:
        if len(roles) != world.n:
            raise ValueError(f"{len(roles)} roles for {world.n} modules")
        self.world = world
        self.seed = seed
        self.authority = Authority(world, convex_transitions=convex_transitions)
        self.authority.on_move = self._on_move
        self.authority.on_abort = self._on_abort
        # The module objects are made in the order in which they take their turns
        # (the model's, see ``allocation_order``), so that the modules of one
        # step lie close together in memory, in the order they are read.
        modules: list = [None] * len(roles)
        for i in self.allocation_order(len(roles), seed):
            modules[i] = Module(i, roles[i])
        self.modules = modules
        # What a move writes for the modules around it, one byte a module (by id)
        # rather than in the module objects: the move notifications then read and
        # write a few bytes close together, not two cold objects a neighbour
        # (the module's and its endpoint's).
        n = len(self.modules)
        # Bit f set: the contact on face f changed since the module's last turn.
        self._sensed = bytearray(n)
        # The faces where a module arriving (leaving) wakes it.
        self._watch = bytearray(b"\x3f") * n
        self._watch_gone = bytearray(b"\x3f") * n
        # Bit f set: the module's endpoint may remember a reply on face f (a
        # superset of ``ep.remembered``, kept after every message read and every
        # forget, so that a clear bit needs no look at the endpoint).
        self._remembered = bytearray(n)
        self.faults = faults or Faults()
        self.policy = FaultPolicy(self.faults, seed) if self.faults.any else None
        self._lossy = self.policy is not None and self.faults.lossy
        self._capacity = self.faults.mailbox_capacity
        self.transport = transport or InProcessTransport()
        self.transport.bind(self.deliver)
        self.transport.attach(len(self.modules))
        # Hand envelopes straight to the transport unless a model times them itself.
        # (Through the class dict: compiled, ``Runtime._post`` would be the C method.)
        self._direct = type(self)._post is Runtime.__dict__["_post"]
        self._instant = (
            self._direct
            and self.latency == 0
            and not self._lossy
            and type(self.transport) is InProcessTransport
            and not self.transport.encode
        )
        self._pos = world.pos
        self._occ = world.occ
        self._world = world
        self.retry_every = retry_every
        self.ctx = Context(self)
        self.t = 0
        self.role_changes: list[tuple[int, str]] = []
        self.sent = 0
        self.delivered = 0
        self.dropped = 0
        self.unroutable = 0  # sent on a face that touches nothing
        self.overflow = 0
        self.link_broken = 0  # arrived after sender and receiver stopped touching
        self.stale = 0  # read by nobody: the receiver moved before its turn
        self.turns = 0
        self.controller_inbox: list[tuple[int, int, tuple]] = []  # (module, kind, body)
        self.controller_delivered = 0
        self.controller_dropped = 0

    # -- set-up ---------------------------------------------------------------------------
    def start(self) -> None:
        """Give every module its first role hook, then a first turn."""
        ctx = self.ctx
        for m in self.modules:
            ctx._m = m
            m.role.on_start(ctx)
        for m in self.modules:
            self.wake(m)

    def allocation_order(self, n: int, seed: int):
        """The module ids in the order their objects are made (called once, by
        the constructor): the order of the turns in a step, where the model
        fixes one.  Memory layout only: it changes no outcome."""
        return range(n)

    async def advance(self) -> list[Move]:
        """Run one time step; return the moves applied in it, in order."""
        raise NotImplementedError

    def wake(self, m: Module) -> None:
        """Give ``m`` a turn as soon as the model allows."""
        raise NotImplementedError

    def request_move(self, m: Module, face: int, kind: str, b: int | None) -> str | None:
        raise NotImplementedError

    # -- messages -------------------------------------------------------------------------
    def endpoint(self, m: Module) -> Endpoint:
        ep = m.ep
        if ep is None:
            m.ep = ep = Endpoint(m.id)
        return ep

    def send(self, m: Module, face: int, env: tuple) -> None:
        """The physical link: the envelope goes to the module touching ``face``."""
        self.sent += 1
        if COMPILED:  # (the world's grid: index arithmetic, no hash probe)
            c = self._pos[m.id]
            step = DELTA[face]
            dest = self._world.at(c + step)
        else:
            dest = self._occ.get(self._pos[m.id] + DELTA[face], -1)
        if dest < 0:
            self.dropped += 1
            self.unroutable += 1
            return
        face_in = OPPOSITE[face]
        if self._instant:
            # In-process, no faults, no latency: it lands now, over a link that
            # was just seen to hold.
            m = self.modules[dest]
            if self._land(m, face_in, env):
                self.wake(m)
        elif self._lossy:
            delays = self.policy.message_delays(m.id)  # type: ignore[union-attr]
            if not delays:
                self.dropped += 1
                return
            for d in delays:
                self._post(m.id, m.moves, dest, face_in, env, d)
        elif self._direct:
            self.transport.send(m.id, m.moves, dest, face_in, env, self.t + self.latency)
        else:
            self._post(m.id, m.moves, dest, face_in, env, 0)

    def _post(
        self, src: int, stamp: int, dest: int, face_in: int, env: tuple, extra: int
    ) -> None:
        """Hand an envelope to the transport, due ``latency + extra`` steps from now."""
        self.transport.send(src, stamp, dest, face_in, env, self.t + self.latency + extra)

    def deliver(self, src: int, stamp: int, dest: int, face: int, env: tuple) -> None:
        """Put an envelope in a mailbox (the transport's callback), if the link it
        was sent over still holds: the sender has not moved since, and it still
        touches the receiver through those faces."""
        m = self.accept(src, stamp, dest, face, env)
        if m is not None:
            self.wake(m)

    def accept(self, src: int, stamp: int, dest: int, face: int, env: tuple) -> Module | None:
        """:meth:`deliver` without the wake-up: the receiver if the envelope
        landed, else ``None`` (counted as dropped)."""
        pos = self._pos
        modules = self.modules
        sender = modules[src]
        if sender.moves != stamp or pos[src] != pos[dest] + DELTA[face]:
            self.dropped += 1
            self.link_broken += 1
            return None
        m = modules[dest]
        if self._land(m, face, env):
            return m
        return None

    def _land(self, m: Module, face: int, env: tuple) -> bool:
        """The envelope reaches ``m``'s mailbox, unless it is full; ``m`` is not
        woken here."""
        if m.mail_env is None:
            # The first message waits in the module itself: no list to make, and
            # none to read at the turn.
            m.mail_face = face
            m.mail_env = env
        else:
            mail = m.mail
            if self._capacity and (2 if mail is None else len(mail) + 2) >= 2 * self._capacity:
                self.overflow += 1
                self.dropped += 1
                return False
            if mail is None:
                # A fresh list (hot from the interpreter's free list) rather than
                # one kept per module: less memory, and one cold object less.
                m.mail = [face, env]
            else:
                mail.append(face)
                mail.append(env)
        self.delivered += 1
        return True

    def broadcast(self, targets, kind: int, body: tuple = ()) -> int:
        """The external controller's broadcast (SPEC 6): a one-way message to each
        module of ``targets`` (ids), read at its next turn as arriving on the face
        ``CONTROLLER_FACE``; each copy is lost with the ``controller_drop``
        probability.  Returns how many arrived."""
        env = (TELL, int(kind), 0, tuple(body))
        policy = self.policy
        modules = self.modules
        arrived = 0
        for mid in targets:
            if policy is not None and not policy.controller_delivers(mid):
                self.controller_dropped += 1
                continue
            m = modules[mid]
            if m.mail_env is None:
                m.mail_face = CONTROLLER_FACE
                m.mail_env = env
            elif m.mail is None:
                m.mail = [CONTROLLER_FACE, env]
            else:
                m.mail.append(CONTROLLER_FACE)
                m.mail.append(env)
            arrived += 1
            self.wake(m)
        self.controller_delivered += arrived
        return arrived

    # -- turns ----------------------------------------------------------------------------
    def turn(self, m: Module) -> None:
        """One turn: position news, every waiting message, the tick, then the
        questions due for (re)transmission."""
        policy = self.policy
        if policy is not None:
            lost = policy.turn_lost(m.id)
            if lost:
                self.pause(m, lost)
                return
        self.turns += 1
        ctx = self.ctx
        ctx._m = m
        m.keep = False
        m.ticks += 1
        if m.moved:
            how, m.moved = m.moved, 0
            role = m.role
            role.on_moved(ctx, how)
        env = m.mail_env
        if env is not None:
            # (A move during the loop empties the mailbox, the list in place, which
            # ends it: what was left was meant for the place the module left.  The
            # messages stay in the mailbox until the loop ends.)
            self._read(m, ctx, m.mail_face, env)
            mail = m.mail
            if mail is not None and m.mail_env is not None:
                i = 0
                while i < len(mail):
                    face = mail[i]
                    env = mail[i + 1]
                    i += 2
                    self._read(m, ctx, face, env)
            m.mail_env = None
            m.mail = None
        role = m.role
        role.on_tick(ctx)
        self._sensed[m.id] = 0
        ep = m.ep
        if ep is not None and ep._out is not None:
            # The questions due (``Endpoint.due``, without the list of pairs): each
            # the first time, then once ``retry_every`` ticks have passed, in the
            # order of their (face, kind).  (Sending runs no role code: the table
            # does not change while it is read.)
            tick = m.ticks
            every = self.retry_every
            if every < 1:
                raise ValueError(f"retry_every must be at least 1, got {every}")
            for key, entry in ep._out.items():
                last = entry[1]
                if last is None or tick - last >= every:
                    entry[1] = tick
                    self.send(m, key >> 16, entry[0])
            m.keep = True
        if m.keep:
            self.wake_later(m)

    def _read(self, m: Module, ctx: Context, face: int, env: tuple) -> int:
        """Deliver one received envelope (``protocols.qr.dispatch``, with the
        module's endpoint, its role read again, and the runtime's ``send``): a
        TELL to ``on_tell``; a QUESTION answered already gets the same reply
        again, a late copy of a replaced one is dropped, else ``on_question``
        runs and its reply, unless None, is sent back and remembered; a REPLY
        to an outstanding question reaches ``on_reply`` once."""
        role = m.role  # (read again: a message may have changed it)
        tag = env[0]
        if tag == TELL:
            role.on_tell(ctx, face, env[1], env[3])
            return 0
        ep = m.ep or self.endpoint(m)
        if tag == QUESTION:
            cached = ep.cached_reply(face, env)
            if cached is not None:
                self.send(m, face, cached)
            elif not ep.stale(face, env):
                body = role.on_question(ctx, face, env[1], env[3])
                if body is not None:
                    self.send(m, face, ep.answer(face, env, body))
        elif tag == REPLY:
            body = ep.match_reply(face, env)
            if body is not None:
                role.on_reply(ctx, face, env[1], body)
        else:
            raise ValueError(f"unknown tag {tag!r} in envelope {env!r}")
        self._remembered[m.id] = ep.remembered
        return 0

    def wake_later(self, m: Module) -> None:
        """Another turn at the module's next opportunity (not this step)."""
        self.wake(m)

    def pause(self, m: Module, steps: int) -> None:
        """``m`` loses its turns for ``steps`` steps (computation delay)."""
        raise NotImplementedError

    def heal(self) -> None:
        """The faults stop from now on: no more drops, duplicates, delays, mailbox
        overflow, lost turns or slow moves.  What was already drawn (messages in
        flight, pauses, moves under way) runs its course."""
        self.faults = Faults()
        self.policy = None
        self._lossy = False
        self._capacity = 0

    def switch_role(self, m: Module, role: Role) -> None:
        if m.ep is not None:
            m.ep.cancel_all()
        m.role = role
        # A new role senses every face until it says otherwise.
        self._watch[m.id] = self._watch_gone[m.id] = 0x3F
        self.role_changes.append((m.id, role.name))
        role.on_start(self.ctx)
        m.keep = True

    # -- moves ----------------------------------------------------------------------------
    def _notify(self, mid: int, how: int) -> None:
        m = self.modules[mid]
        if how <= PULLED or not m.moved or m.moved > PULLED:
            # A denial or an abort never hides a change of place still unread: a
            # module pushed in the step in which its own request was denied must
            # learn that it was pushed.
            m.moved = how
        if how <= PULLED:
            m.moves += 1
            # Every face link of a module that moved broke: what it had received
            # there but not read yet was meant for the place it left.
            self._sensed[mid] = 0x3F
            if m.mail_env is not None:
                self.stale += 1
                m.mail_env = None
                if m.mail:
                    self.stale += len(m.mail) // 2
                    m.mail.clear()
            if m.ep is not None:
                # Its neighbours are new: questions asked of the old ones, and the
                # replies remembered for them, no longer mean anything.
                m.ep.cancel_all()
                m.ep.forget()
            self._remembered[mid] = 0
        self.wake(m)

    def _on_abort(self, mid: int) -> None:
        """A delayed move was aborted on completion: tell the mover."""
        self._notify(mid, ABORTED)

    def _on_move(self, move: Move) -> None:
        """A move was applied: tell the movers, and wake every module whose face
        contacts changed (that is what their sensors see)."""
        self._notify(move.mid, MOVED)
        if move.partner >= 0:
            self._notify(move.partner, PUSHED if move.kind == PUSH else PULLED)
        modules = self.modules
        world = self._world
        occ = self._occ
        sensed = self._sensed
        remembered = self._remembered
        src = move.src
        dst = move.dst
        kind = move.kind
        # The cells whose occupancy changed: the mover's two, and the partner's.
        if kind == PULL:
            c0, c1, c2, k = src - (dst - src), src, dst, 3
        elif kind == PUSH:
            c0, c1, c2, k = src, dst, dst + (dst - src), 3
        else:
            c0, c1, c2, k = src, dst, 0, 2
        for j in range(k):
            c = c0 if j == 0 else (c1 if j == 1 else c2)
            arrived = world.at(c) >= 0 if COMPILED else c in occ
            watch = self._watch if arrived else self._watch_gone
            for f in range(6):
                delta = DELTA[f]
                if COMPILED:
                    nb = world.at(c + delta)
                else:
                    nb = occ.get(c + delta, -1)
                if nb >= 0:
                    face = OPPOSITE[f]
                    bit = 1 << face
                    sensed[nb] |= bit
                    if remembered[nb] & bit:
                        ep = modules[nb].ep
                        ep.forget(face)  # another neighbour there now
                        remembered[nb] = ep.remembered
                    if watch[nb] & bit:
                        self.wake(modules[nb])

    # -- figures --------------------------------------------------------------------------
    def counters(self) -> dict[str, int]:
        a = self.authority
        return {
            "messages_sent": self.sent,
            "messages_delivered": self.delivered,
            "messages_dropped": self.dropped,
            "messages_unroutable": self.unroutable,
            "messages_link_broken": self.link_broken,
            "messages_stale": self.stale,
            "mailbox_overflow": self.overflow,
            "moves_granted": a.granted,
            "moves_denied": sum(a.denied.values()),
            "moves_aborted": a.aborted,
            "turns": self.turns,
            "controller_delivered": self.controller_delivered,
            "controller_dropped": self.controller_dropped,
        }
