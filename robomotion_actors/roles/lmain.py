"""The L-MAIN role (paper, Algorithms 3 and 5).

The L-main owns its L-group's status and decisions:

* at the front (Algorithm 5 and Theorem 1): an alt-frontend completes its
  L-children, then takes the true-frontend status from the L-group behind it
  (STOP-BEING-FRONTEND / BECOME-TRUE-FRONTEND); a true-frontend starts a new
  L-group ahead (INIT-LMAIN) only once it stands on the ground or on a complete
  column (every L-group below it is complete), and the column to its left is
  complete too: assembly goes bottom-up and sideways.  It asks (ASM-READY, down
  and to the left, relayed by the L-children there); an L-main answers once it
  is complete and its own column below is;
* at the back: once the L-group above and the one to its right have started to
  disassemble (it asks them, DIS-READY, up and to the right; no L-group there
  is an answer too), it checks the spaces behind L-child-2, itself and
  L-child-1 (and the path space) in that order, and hands its backend status to
  the L-group ahead (BECOME-BACKEND), whose reply turns it free;
* REVERSE-DIRECTION (Algorithm 5, Propositions 10 to 17): it keeps the count of
  reversals it acted on; a request with a count up to it is acknowledged only,
  one above the next is ignored (the asker repeats), and the next one is acted
  on exactly once: the direction is reversed, frontend and backend swap (a
  backend becomes an alt-frontend, which takes the true-frontend status only
  from an L-group behind it that has none; an alt-frontend becomes a backend
  with nothing behind it to check, which still comes apart only after the
  L-groups above and to its right), and the request goes on to the
  L-mains ahead and behind through the question-reply layer.  The next count is
  accepted only once both have answered (or nobody is there);
* CHANGE-DIRECTION (paper, 3.6 and 7.3; built, left and right, for a robot one tunnel wide and
  one to three high, or two wide and one or two high: boxes ``a x 2 x 2``, ``a x 2 x 4``,
  ``a x 2 x 6``, ``a x 4 x 2``, ``a x 4 x 4``): a
  frontend keeps the turn pending, hands it on in INIT-LMAIN, and takes it at the next front
  hand-over; the count of turns acted on is inherited by every L-main made after them.  After a
  turn, a REVERSE-DIRECTION or a second turn from the controller is acted on first by a backend
  only (the new section has one once the junction is gone), which passes it on.  The
  junction's roles and the protocol are in ``roles/turn.py``;
* it re-initialises both L-children (INIT-LCHILD) whenever its status changes; their replies
  say what touches them outward;
* what it knows of its neighbours is its own (docs/neighbours.md): below, sensed (is its down
  face on the ground?); left, what the L-main that made it had just been told by its left
  neighbour (or, in the start box, sensed itself); above and to the right, the L-children's
  report, a question from above, and (at the front, for turns) what INIT-LMAIN handed on.

Questions between L-groups carry the count of reversals of the asker, and are
answered only by an L-main with the same count: what an L-group of the old
direction says means nothing to one of the new.
"""

from __future__ import annotations

from ..physics.lattice import OPPOSITE
from ..runtime.actor import MOVED, PULLED, PUSHED, Role
from . import orders as o
from .lchild import direct

# Phases of a backend L-main.
B_WAIT, B_CHECK_CHILD2, B_CHECK_SELF, B_CHECK_CHILD1, B_CLEAR, B_TELL, B_HANDOVER = range(1, 8)
# Phases of a frontend L-main.
F_ASKED = 1  # true-frontend: asked the module ahead to become an L-main
F_REVERSED = 2  # alt-frontend that was a backend: another L-group may stand beyond it

V_ACK, H_ACK = 1, 2

# Questions an L-main may have outstanding that a reversal makes meaningless.
_STATUS_QUESTIONS = (
    o.INIT_LMAIN,
    o.STOP_BEING_FRONTEND,
    o.BECOME_BACKEND,
    o.READY_TO_DIS,
    o.DIS_READY,
    o.ASM_READY,
    o.MOVE_DIRECTION,
)


class LMain(Role):
    __slots__ = ("fwd", "side", "up", "status", "flags", "acks", "phase", "dirty", "rev", "turns")
    name = "lmain"

    def __init__(
        self,
        fwd: int,
        side: int,
        up: int,
        status: int,
        flags: int,
        initialized: bool = False,
        rev: int = 0,
    ) -> None:
        self.fwd = fwd
        self.side = side
        self.up = up
        self.status = status
        self.flags = flags
        self.acks = V_ACK | H_ACK if initialized else 0
        self.phase = B_WAIT if status == o.BACKEND else 0
        self.dirty = True
        self.rev = rev  # REVERSE-DIRECTION requests acted on (the next one expected: rev + 1)
        # CHANGE-DIRECTION: the count of those acted on (by this L-group or before it was made,
        # low 16 bits) and the one to take at the next front hand-over (count * 4 + turn + 1,
        # above them; 0: none).  One int, so that the state stays a short flat tuple.
        self.turns = 0

    @property
    def turn(self) -> int:
        """The count of CHANGE-DIRECTION requests acted on."""
        return self.turns & 0xFFFF

    @turn.setter
    def turn(self, count: int) -> None:
        self.turns = self.turns & ~0xFFFF | count & 0xFFFF

    @property
    def pending(self) -> tuple[int, int] | None:
        """``(count, turn)`` of the turn this frontend will take, or ``None``."""
        p = self.turns >> 16
        return (p >> 2, (p & 3) - 1) if p else None

    @pending.setter
    def pending(self, value: tuple[int, int] | None) -> None:
        p = 0 if value is None else value[0] << 2 | value[1] + 1
        self.turns = self.turns & 0xFFFF | p << 16

    # -- the L-children -----------------------------------------------------------------
    def _init_children(self, ctx, present_only: bool = False) -> None:
        """INIT-LCHILD to both places; with ``present_only``, a place with nobody
        in it counts as answered (an L-group taken apart before it was complete)."""
        self.acks = 0
        frame = (self.status, self.fwd, self.side, self.up, self.rev)
        for face, child, ack in ((self.up, o.LCHILD1, V_ACK), (self.side, o.LCHILD2, H_ACK)):
            if present_only and not ctx.touching(face):
                self.acks |= ack
                self.flags &= ~(o.START_UP if ack == V_ACK else o.START_SIDE)  # (no report)
                ctx.cancel(face, o.INIT_LCHILD)  # nobody may take the place in an old frame
            else:
                ctx.ask(face, o.INIT_LCHILD, (child, *frame))

    def _set_status(self, ctx, status: int) -> None:
        self.status = status
        self.phase = B_WAIT if status == o.BACKEND else 0
        self.dirty = True
        self._init_children(ctx)
        ctx.stay_awake()

    def on_start(self, ctx) -> None:
        self.sense_below(ctx)
        if self.flags & o.START:
            # The start box, every neighbour in place: what touches the left face is the left
            # neighbour's L-child-2; the L-children report what touches them outward (up, to
            # the side) in their reply to INIT-LCHILD, asked here without waiting (the L-group
            # stays complete; what needs the two reports waits while ``START`` is set).
            if ctx.touching(OPPOSITE[self.side]):
                self.flags |= o.HAS_LEFT | o.LEFT_TOLD
            else:
                self.flags |= o.ASM_LEFT
            frame = (self.status, self.fwd, self.side, self.up, self.rev)
            ctx.ask(self.up, o.INIT_LCHILD, (o.LCHILD1, *frame))
            ctx.ask(self.side, o.INIT_LCHILD, (o.LCHILD2, *frame))
        if self.acks != V_ACK | H_ACK:
            self._init_children(ctx)
        ctx.stay_awake()

    # -- what it knows of its neighbours (docs/neighbours.md) ------------------------------
    def sense_below(self, ctx) -> None:
        """Below: an L-main not on the ground has a tunnel below it (a robot is a box of
        tunnels standing on the ground, and every frame keeps ``up``); one on the ground has
        no column below to wait for (paper, Algorithm 5: "on ground level or ...")."""
        flags = self.flags
        if ctx.on_ground(OPPOSITE[self.up]):
            self.flags = flags & ~o.HAS_BELOW | o.ASM_BELOW
        elif not flags & o.HAS_BELOW:
            self.flags = flags & ~o.ASM_BELOW | o.HAS_BELOW

    def _report(self, up: bool, touching: int) -> None:
        """An L-child's reply to INIT-LCHILD: does a module touch it outward (L-child-1: up,
        L-child-2: to the side)?  Asked at every change of status, so a backend hears it as it
        becomes one: nobody there, and the L-group there has come apart (or there is none),
        which the checks behind wait for (DIS-READY).  Somebody above, at any status, is the
        level above (modules keep to the tunnels).  In the start box it is exact both ways."""
        has, dis, start = (
            (o.HAS_ABOVE, o.DIS_UP, o.START_UP) if up else (o.HAS_RIGHT, o.DIS_SIDE, o.START_SIDE)
        )
        flags = self.flags
        if flags & start:
            flags &= ~start
            self.flags = flags & ~dis | has if touching else flags & ~has | dis
        elif touching and up and not flags & has:
            self.flags = flags & ~dis | has
        elif not touching and self._is_back():
            self.flags = flags | dis

    @property
    def complete(self) -> bool:
        return self.acks == V_ACK | H_ACK

    # -- messages -----------------------------------------------------------------------
    def on_tell(self, ctx, face, kind, body):
        if kind == o.DIS_READY or kind == o.ASM_READY:
            # A hint, ahead of the answer to the question (which stays the rule):
            # relayed by the L-child on ``face`` as soon as the L-group beyond knew.
            if body[0] == self.rev:
                if kind == o.DIS_READY:
                    bit = o.DIS_UP if face == self.up else o.DIS_SIDE if face == self.side else 0
                else:
                    down, left = OPPOSITE[self.up], OPPOSITE[self.side]
                    bit = o.ASM_BELOW if face == down else o.ASM_LEFT if face == left else 0
                if bit == o.ASM_LEFT and self.flags & o.HAS_LEFT:
                    self.flags |= o.LEFT_TOLD  # the left neighbour at this slice told it
                if bit and not self.flags & bit:
                    self.flags |= bit
                    ctx.stay_awake()
            return
        if kind == o.CHANGE_DIRECTION and face == o.CONTROLLER_FACE:
            count, turn = body[0], body[1]
            if count <= self.turn:
                ctx.to_controller(o.ACK_CHANGE_DIRECTION, (count,))
            elif count == self.turn + 1 and self.pending is None:
                from .turn import may_turn, relay_turn

                if self.turn:  # a turn after a turn: it comes from behind (roles/turn.py)
                    relay_turn(self, ctx, (count, turn, self.rev))
                elif may_turn(self, turn):
                    self.pending = (count, turn)  # taken at the next front hand-over
            return
        if kind == o.REVERSE_DIRECTION and face == o.CONTROLLER_FACE:
            count = body[0]
            if len(body) > 1 and count == self.rev + 1:
                from .turn import holds_reverse

                if holds_reverse(self, body[1]):
                    return  # after a turn: not yet (the controller repeats it)
            if count == self.rev + 1 and not self._spreading(ctx):
                self._reverse(ctx, count, -1)
            if count <= self.rev:
                ctx.to_controller(o.ACK_REVERSE_DIRECTION, (count,))

    def on_question(self, ctx, face, kind, body):
        up, side, fwd = self.up, self.side, self.fwd
        if kind == o.REVERSE_DIRECTION:
            # From the L-main ahead or behind, which acted on every request up to
            # ``count``: an L-main left behind (made in the old direction by a late
            # INIT-LMAIN) acts on each of those it missed, in order, once each.
            count = body[0]
            if count > self.rev and not self._spreading(ctx):
                for k in range(self.rev + 1, count + 1):
                    self._reverse(ctx, k, face)
            return () if count <= self.rev else None
        if kind == o.CHANGE_DIRECTION:
            from .turn import turn_question

            return turn_question(self, ctx, face, body)
        if kind == o.BECOME_HEADLESS or kind == o.JUNCTION:
            from .turn import headless_question

            return headless_question(self, ctx, face, kind, body)
        if body and body[-1] != self.rev and kind in o.BETWEEN_GROUPS:
            return None  # asked in another direction: wait until both agree
        if kind == o.DIS_READY:
            # From below or from the left: has this L-group started to come apart?
            if face != OPPOSITE[up] and face != OPPOSITE[side]:
                return None
            return (self.rev,) if self.phase >= B_TELL and self._is_back() else None
        if kind == o.ASM_READY:
            # From above or from the right: is this column complete?
            if face != up and face != side:
                return None
            if face == up and not self.flags & o.HAS_ABOVE:
                self.flags = self.flags & ~o.DIS_UP | o.HAS_ABOVE  # told: a level above
            if not self.complete:
                return None
            if not self.flags & o.ASM_BELOW:
                self._ask_below(ctx)
                return None
            return (self.rev,)
        if kind == o.STOP_BEING_FRONTEND and face == fwd:
            status = self.status
            if status == o.ALT_FRONT:
                return None  # not before it holds the true-frontend status itself
            if status == o.TRUE_FRONT:
                if len(body) == 3:  # the L-group ahead will turn (roles/turn.py)
                    from .turn import hold

                    hold(self, ctx)
                else:
                    self._set_status(ctx, o.MIDDLE)
            return ()
        if kind == o.BECOME_BACKEND and face == OPPOSITE[fwd]:
            if self.status == o.MIDDLE:
                self._set_status(ctx, o.BACKEND)
                return ()
            if self._is_back():
                return ()
            return None  # a frontend cannot take the backend status
        if kind == o.MOVE_DIRECTION and face == fwd:
            # The new backend ahead directs this module: it accepted the handover.
            if self.phase == B_HANDOVER and self._is_back():
                from .free import Free

                ctx.become(Free(*body))
                return ()
            return None
        return None

    def on_reply(self, ctx, face, kind, body):
        if kind == o.BECOME_HEADLESS or kind == o.JUNCTION:
            from .turn import deciding_reply

            deciding_reply(self, ctx, face, kind, body)
            return
        if kind == o.INIT_LCHILD:
            self.acks |= V_ACK if face == self.up else H_ACK
            if body:
                self._report(face == self.up, body[0])
        elif kind == o.STOP_BEING_FRONTEND:
            # BECOME-TRUE-FRONTEND: the L-group behind gave up its frontend status.
            if self.status == o.ALT_FRONT:
                from .turn import T_AGREED, T_PASS

                # (A level above turns only where the bottom told it to: T_AGREED.)
                passed = self.phase == T_PASS or (
                    self.flags & o.HAS_BELOW and self.phase != T_AGREED
                )
                self._set_status(ctx, o.TRUE_FRONT)
                if self.pending is not None and not passed:
                    from .turn import start

                    start(self, ctx)
        elif kind == o.INIT_LMAIN or kind == o.REVERSE_DIRECTION or kind == o.CHANGE_DIRECTION:
            pass
        elif body and body[-1] != self.rev and kind in o.BETWEEN_GROUPS:
            return  # an answer given in the other direction
        elif kind == o.DIS_READY:
            self.flags |= o.DIS_UP if face == self.up else o.DIS_SIDE
        elif kind == o.ASM_READY:
            if face == OPPOSITE[self.up]:
                self.flags |= o.ASM_BELOW
            else:
                self.flags |= o.ASM_LEFT | (o.LEFT_TOLD if self.flags & o.HAS_LEFT else 0)
        elif kind == o.READY_TO_DIS and body[0] == o.NOT_A_CHILD and self._is_back():
            # The L-child there went free (a reversal came between): make it one again.
            child, ack = (o.LCHILD1, V_ACK) if face == self.up else (o.LCHILD2, H_ACK)
            self.acks &= ~ack
            frame = (self.status, self.fwd, self.side, self.up, self.rev)
            ctx.ask(face, o.INIT_LCHILD, (child, *frame))
            if self.phase < B_TELL:
                self.phase = B_WAIT
        elif kind == o.READY_TO_DIS:
            ok = body[0] == 1
            if self.phase == B_CHECK_CHILD2 and face == self.side and ok:
                self.phase = B_CHECK_SELF
                self._tell_behind(ctx)
            elif self.phase == B_CHECK_CHILD1 and face == self.up and ok:
                self.phase = B_CLEAR
        elif kind == o.BECOME_BACKEND:
            # BECOME-FREE: the L-group ahead is the backend now.
            if self.phase == B_HANDOVER:
                from .free import Free

                ctx.become(Free(rev=self.rev))
                return
        ctx.stay_awake()

    def on_moved(self, ctx, how):
        """Pulled or pushed out of its place (a straggler took it for a free module after
        a reversal): no longer the middle of an L-group, it becomes free where it is."""
        if how == MOVED or how == PUSHED or how == PULLED:
            from .free import Free

            ctx.become(Free(rev=self.rev))

    # -- reversal -----------------------------------------------------------------------
    def _spreading(self, ctx) -> bool:
        """Still passing the last reversal on to the L-main ahead or behind?"""
        fwd = self.fwd
        back = OPPOSITE[fwd]
        for face in (fwd, back):
            if ctx.asking(face, o.REVERSE_DIRECTION) and not ctx.touching(face):
                ctx.cancel(face, o.REVERSE_DIRECTION)  # nobody there: nobody to tell
        return ctx.asking(fwd, o.REVERSE_DIRECTION) or ctx.asking(back, o.REVERSE_DIRECTION)

    def _reverse(self, ctx, count: int, came_from: int) -> None:
        """Act on REVERSE-DIRECTION ``count`` (exactly once: ``count == rev + 1``)."""
        self.rev = count
        old = self.fwd
        for face in range(6):
            for kind in _STATUS_QUESTIONS:
                ctx.cancel(face, kind)
        for face in (old, OPPOSITE[old]):
            if face != came_from and ctx.touching(face):
                ctx.ask(face, o.REVERSE_DIRECTION, (count,))
        self.fwd = OPPOSITE[old]
        # What the neighbours said was said in the old direction (an L-child's report from
        # the start box still to come is not).
        self.flags = o.initial_flags(self.flags & o.NEIGHBOURS) | self.flags & o.START
        status = self.status
        if status == o.MIDDLE:
            self._set_status(ctx, o.MIDDLE)
        elif status == o.TRUE_FRONT:
            self._set_status(ctx, o.BACKEND)
            self.flags |= o.RECHECK
        elif status == o.ALT_FRONT and self.phase != F_REVERSED:
            # Nothing stands beyond a new alt-frontend (paper, Proposition 13): as
            # a backend it is clear behind at once; one not yet complete is taken
            # apart as it is.  But not before the L-groups above and to the right
            # have started (disassembly top-down, as for any backend): its
            # L-children stay BACKEND, which the backend ahead of it cannot free
            # (freed at once, an L-child-1 left its place, which read as "nobody
            # above", and the level above, not yet reversed, ran 2 slices ahead).
            self.status = o.BACKEND
            self.phase = B_CLEAR
            self.dirty = True
            self._init_children(ctx, present_only=not self.complete)
            ctx.stay_awake()
        elif status == o.ALT_FRONT:
            # Was a backend, maybe with another, half taken apart, beyond it: the
            # checks behind it are made again (of the L-children still there).
            self.status = o.BACKEND
            self.phase = B_WAIT
            self.flags |= o.RECHECK
            self.dirty = True
            self._init_children(ctx, present_only=True)
            ctx.stay_awake()
        else:
            self._set_status(ctx, o.ALT_FRONT)
            self.phase = F_REVERSED

    # -- questions to the neighbours ------------------------------------------------------
    def _ask_below(self, ctx) -> None:
        """Is the column below (and, for a true-frontend, to the left) complete?"""
        flags = self.flags
        if not flags & o.ASM_BELOW:
            below = OPPOSITE[self.up]
            if not ctx.asking(below, o.ASM_READY):
                ctx.ask(below, o.ASM_READY, (self.rev,))

    def _tell_behind(self, ctx) -> None:
        """Made a backend by a reversal, on the first check of the space behind itself: the
        module there may be an L-main made by a late copy of this one's INIT-LMAIN of the old
        direction, after it was told the reversal as a free module.  Told it once more, it
        acts on what it missed (else it stays there, an alt-frontend of the old direction, and
        this backend waits for the space to clear: soak seed 7, run 940)."""
        behind = OPPOSITE[self.fwd]
        if self.flags & o.RECHECK and ctx.touching(behind):
            ctx.ask(behind, o.REVERSE_DIRECTION, (self.rev,))

    def _is_back(self) -> bool:
        return self.status == o.BACKEND or self.status == o.BACKEND_CLEAR

    # -- decisions ----------------------------------------------------------------------
    def watched(self) -> int:
        """The faces whose contact changes matter to this L-main now."""
        status = self.status
        if status == o.TRUE_FRONT:
            return 1 << self.fwd  # a module arriving ahead
        if status == o.BACKEND:
            return 1 << OPPOSITE[self.fwd]  # modules behind, to direct and to wait for
        return 0

    def on_tick(self, ctx):
        status = self.status
        dirty = self.dirty
        if dirty:
            ctx.watch(self.watched())
        if status == o.MIDDLE:
            self.dirty = False
            return
        self.dirty = False
        complete = self.complete
        if (status == o.TRUE_FRONT or status == o.ALT_FRONT) and complete:
            flags = self.flags
            if flags & o.ASM_BELOW and not flags & (o.ASM_TOLD | o.START):
                # This column is complete up to here: a hint to the L-groups above
                # and to the right, which would otherwise ask.
                self.flags = flags | o.ASM_TOLD
                if flags & o.HAS_ABOVE:
                    ctx.tell(self.up, o.ASM_READY, (self.rev,))
                if flags & o.HAS_RIGHT:
                    ctx.tell(self.side, o.ASM_READY, (self.rev,))
        if status == o.TRUE_FRONT:
            if not complete:
                return
            flags = self.flags
            # A new L-group ahead, once a module stands there and this L-group
            # rests on complete columns below and to its left (paper, Theorem 1:
            # at most one new L-group hangs off the front of a tunnel).
            if self.phase != 0:
                return
            if not flags & o.ASM_BELOW:
                self._ask_below(ctx)
            if not flags & o.ASM_LEFT:
                left = OPPOSITE[self.side]
                if not ctx.asking(left, o.ASM_READY):
                    ctx.ask(left, o.ASM_READY, (self.rev,))
            if flags & o.ASM_BELOW and flags & o.ASM_LEFT and ctx.touching(self.fwd):
                if flags & o.START:
                    return  # (the start box: its L-children's reports are not in yet)
                # Its neighbours, for the new L-main: below, it senses itself; left, what this
                # one was told by the left neighbour at its slice (just now: ASM-READY); above
                # and to the right, the tunnels there (docs/neighbours.md).
                left = o.HAS_LEFT if flags & o.LEFT_TOLD else 0
                nb = flags & (o.HAS_ABOVE | o.HAS_RIGHT) | left
                body = (self.fwd, self.side, self.up, nb, self.rev)
                if self.turn or self.pending:
                    body = (*body, self.turn, *(self.pending or ()))
                    if self.pending:  # and the counts of a turn of several tunnels
                        from .turn import init_counts

                        body = (*body, *init_counts(self))
                ctx.ask(self.fwd, o.INIT_LMAIN, body)
                self.phase = F_ASKED
        elif status == o.ALT_FRONT:
            # Complete: take the true-frontend status from the L-group behind.
            behind = OPPOSITE[self.fwd]
            if complete and not ctx.asking(behind, o.STOP_BEING_FRONTEND):
                # (With a turn to take, the L-group behind is told: its path module holds.)
                pending = self.pending
                if pending:
                    from .turn import T_PASS, ask_level

                    if ask_level(self, ctx):
                        return  # the tunnel above must turn at this slice too: asked
                    if self.phase == T_PASS:
                        pending = None  # it has passed this slice: taken at the next one
                body = (*pending, self.rev) if pending else (self.rev,)
                ctx.ask(behind, o.STOP_BEING_FRONTEND, body)
        else:
            self._backend(ctx, complete, dirty)

    def _backend(self, ctx, complete: bool, dirty: bool) -> None:
        behind = OPPOSITE[self.fwd]
        phase = self.phase
        # Modules behind the L-main go behind L-child-1 (up).
        goto_up = o.order(o.GOTO, self.fwd, self.side, self.up, self.up, self.rev)
        direct(ctx, behind, goto_up if self.status == o.BACKEND else None, dirty)
        if phase == B_WAIT:
            # (After a reversal, an L-child place may have been left: nobody to wait for.)
            for face, ack in ((self.up, V_ACK), (self.side, H_ACK)):
                if not self.acks & ack and not ctx.touching(face):
                    ctx.cancel(face, o.INIT_LCHILD)
                    self.acks |= ack
                    self.flags &= ~(o.START_UP if ack == V_ACK else o.START_SIDE)
            if self.complete:
                self.phase = phase = B_CHECK_CHILD2
        # (An L-child place left empty, in an L-group taken apart before a
        # reversal, has nothing to check.)
        if phase == B_CHECK_CHILD2:
            if not ctx.touching(self.side):
                self.phase = phase = B_CHECK_SELF
                self._tell_behind(ctx)
            elif not ctx.asking(self.side, o.READY_TO_DIS):
                ctx.ask(self.side, o.READY_TO_DIS)
        if phase == B_CHECK_SELF:
            if not ctx.touching(behind):
                self.phase = phase = B_CHECK_CHILD1
        if phase == B_CHECK_CHILD1:
            if not ctx.touching(self.up):
                self.phase = phase = B_CLEAR
            elif not ctx.asking(self.up, o.READY_TO_DIS):
                # (On a first pass of two, L-child-1 must keep its path module waiting.)
                final = 0 if self.flags & (o.RECHECK | o.JUNCTION_G) else 1
                ctx.ask(self.up, o.READY_TO_DIS, (final,))
        if phase == B_CLEAR and self.flags & o.RECHECK:
            # Made a backend by a reversal: a free module still on its way by an order
            # of the old direction (or a move granted before it) may have landed behind
            # a place already found clear.  Once more, in the same order (Proposition 14).
            self.flags &= ~o.RECHECK
            self.phase = phase = B_CHECK_CHILD2
            ctx.stay_awake()
            return
        if phase == B_CLEAR and self.flags & o.START:
            return  # (the start box: its L-children's reports are not in yet)
        if phase == B_CLEAR:
            # Clear behind: disassemble once the L-groups above and to the right
            # have started (disassembly goes top-down and sideways).  Nobody in an
            # L-child place: no L-group can stand beyond it.
            flags = self.flags
            for face, bit in ((self.up, o.DIS_UP), (self.side, o.DIS_SIDE)):
                if flags & bit:
                    continue
                if not ctx.touching(face):
                    self.flags = flags = flags | bit
                elif not ctx.asking(face, o.DIS_READY):
                    ctx.ask(face, o.DIS_READY, (self.rev,))
            if flags & o.DIS_UP and flags & o.DIS_SIDE:
                self.phase = phase = B_TELL
                # Coming apart: a hint to the L-groups below and to the left.
                if flags & o.HAS_BELOW:
                    ctx.tell(OPPOSITE[self.up], o.DIS_READY, (self.rev,))
                if flags & o.HAS_LEFT:
                    ctx.tell(OPPOSITE[self.side], o.DIS_READY, (self.rev,))
                if self.status == o.BACKEND:
                    self.status = o.BACKEND_CLEAR
                    self._init_children(ctx)
                ctx.watch(self.watched())
        if phase == B_TELL:
            # Coming apart: an L-child place left empty has nobody to tell any more.
            for face, ack in ((self.up, V_ACK), (self.side, H_ACK)):
                if not self.acks & ack and not ctx.touching(face):
                    ctx.cancel(face, o.INIT_LCHILD)
                    self.acks |= ack
            if self.complete:
                ctx.ask(self.fwd, o.BECOME_BACKEND, (self.rev,))
                self.phase = B_HANDOVER
