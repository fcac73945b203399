"""The FREE role (paper, Algorithms 2 and 4): follow the most recent order.

A free module remembers one order and the frame it came with.  It executes the
order when the move is possible; when the way is blocked by a module it sleeps
until a contact on its faces changes, otherwise it tries again next turn.
"""

from __future__ import annotations

from ..physics.lattice import OPPOSITE
from ..physics.rules import NOTHING_TO_PULL, OCCUPIED, PULL, PUSH, SLIDE
from ..runtime.actor import MOVED, PULLED, PUSHED, Role
from . import orders as o


class Free(Role):
    __slots__ = ("order", "fwd", "side", "up", "face", "rev", "moving")
    name = "free"

    def __init__(
        self,
        order: int = o.NONE,
        fwd: int = 0,
        side: int = 2,
        up: int = 4,
        face: int = 0,
        rev: int = 0,
    ) -> None:
        self.order = order
        self.fwd = fwd
        self.side = side
        self.up = up
        self.face = face
        self.rev = rev  # the count of reversals of whoever gave the order
        self.moving = False  # a move asked for whose outcome has not come yet

    # -- messages -----------------------------------------------------------------------
    def on_question(self, ctx, face, kind, body):
        if kind == o.MOVE_DIRECTION:
            if body[5] < self.rev:
                return ()  # given before a reversal this module has heard of: too late
            if body[0] == o.HOLD and self.moving:
                return None  # a turn junction forms: only once this module stays where it is
            if self.order == o.PUSH_ME and body[0] == o.AHEAD and face == OPPOSITE[self.fwd]:
                # The path module behind clears the way of stragglers; this one is
                # the path module of a true-frontend itself, and stays.
                return ()
            if self.order == o.PUSH_ME and (
                body[0] != o.PUSH_ME or (body[1] != self.fwd and body[1] != OPPOSITE[self.fwd])
            ):  # (a turn: another module behind is asked)
                ctx.cancel(OPPOSITE[self.fwd], o.PUSH_REQUEST)
            self.order, self.fwd, self.side, self.up, self.face, self.rev = body
            if self.order == o.PUSH_ME:
                self._clear_ahead(ctx)
            ctx.watch(self.watched())
            ctx.stay_awake()
            return ()
        if kind == o.PUSH_REQUEST:
            # The module on ``face`` asks to be pushed away along ``face``.  Only a
            # module on its way forward through the tunnel pushes: one that has
            # just pushed (and so has no order yet) must not push twice.
            if self.order != o.FORWARD or ctx.requested or not ctx.can_move(face, PUSH):
                return None
            ctx.move(face, PUSH)
            self.moving = True
            return ()
        if (kind == o.INIT_LMAIN or kind == o.INIT_LCHILD) and self.moving:
            # On its way out of this place (a move granted, maybe slow, or not yet
            # judged): it cannot be the L-group module standing here.  Taken on now,
            # the move would carry it away as a free module without an order, where
            # nobody directs it.  Not yet: the asker repeats, to whoever is there then.
            return None
        if kind == o.INIT_LMAIN:
            from .lmain import LMain

            fwd, side, up, neighbours, rev = body[:5]
            if OPPOSITE[face] != fwd:
                return None
            if rev < self.rev:
                return ()  # asked before a reversal that this module has heard of
            # Below, the new L-main senses itself (LMain.sense_below); the rest is what the
            # builder sensed or was told (docs/neighbours.md).
            flags = o.initial_flags(neighbours & ~o.HAS_BELOW)
            if len(body) > 8:
                flags |= body[8]  # a side-by-side turn's countdown (roles/turn.py)
            if len(body) > 9 and body[9]:
                from .turn import with_gtent

                flags = with_gtent(flags, body[9])  # a grid's tentative count (roles/turn.py)
            main = LMain(fwd, side, up, o.ALT_FRONT, flags, rev=rev)
            if len(body) > 5:
                main.turn = body[5]  # the turns (CHANGE-DIRECTION) acted on before it
                if len(body) > 7:
                    main.pending = (body[6], body[7])  # a turn the front will take
            ctx.become(main)
            return ()
        if kind == o.INIT_LCHILD:
            if body[5] < self.rev:
                # A late copy of a question from before a reversal this module has heard
                # of (read from the mailbox after its asker reversed, went free and moved
                # away, which makes the reply cache forget it): taken on, it would make
                # this module the L-child of an L-group that is not there, which no order
                # frees.  An L-main still asking in an older direction catches up and asks
                # again, in the new one.
                return None
            from .lchild import make_lchild

            ctx.become(make_lchild(body))
            return ()
        if kind == o.BACK_CLEAR:
            return (0 if ctx.touching(OPPOSITE[body[0]]) else 1,)
        if kind == o.DIS_READY:
            return (body[0],)  # no L-group here: nothing to wait for
        if kind == o.READY_TO_DIS:
            return (o.NOT_A_CHILD,)  # asked as an L-child it no longer is
        if kind == o.REVERSE_DIRECTION:
            return ()  # not an L-main: nothing to reverse
        if kind == o.JUNCTION:
            # A turn junction asks (roles/turn.py): held by no L-group; its order; and, along
            # the face given, whether nobody is behind it.
            behind = body[1] if len(body) > 1 and 0 <= body[1] < len(OPPOSITE) else 0
            return (0, self.order, 0 if ctx.touching(OPPOSITE[behind]) else 1)
        return None

    def on_moved(self, ctx, how):
        # Any outcome ends the move under way (a module busy moving is nobody's partner;
        # one pushed or pulled in the step its own request was denied hears only that).
        self.moving = False
        code = self.order
        if how == MOVED:
            self.order = o.ENTER if code == o.GOTO_ENTER else o.NONE
        elif how == PUSHED:
            if code == o.PUSH_ME:
                ctx.cancel(OPPOSITE[self.fwd], o.PUSH_REQUEST)
                self.order = o.AHEAD
            else:
                self.order = o.NONE
        elif how == PULLED:
            self.order = o.NONE
        else:  # denied or aborted: try again
            ctx.stay_awake()
        ctx.watch(self.watched())

    def watched(self) -> int:
        """The faces whose contact changes can make this order possible."""
        code = self.order
        fwd = self.fwd
        behind = OPPOSITE[fwd]
        if code == o.NONE:
            return 0
        if code == o.FORWARD or code == o.ENTER:
            return 1 << fwd
        if code == o.AHEAD:
            return 1 << OPPOSITE[self.side] | 1 << OPPOSITE[self.up] | 1 << behind
        if code == o.GOTO or code == o.GOTO_ENTER:
            return 1 << self.face
        return 1 << fwd | 1 << behind  # PUSH_ME, WAIT_PULL, FORWARD_PULL

    # -- acting -------------------------------------------------------------------------
    def on_tick(self, ctx):
        code = self.order
        if code == o.NONE or ctx.requested:
            return
        fwd = self.fwd
        if code == o.FORWARD:
            for c in (OPPOSITE[self.up], OPPOSITE[self.side]):  # empty L-child places
                if not ctx.touching(c) and ctx.can_move(c) and self.face != o.NOT_INTO + c:
                    self._go(ctx, c)
                    return
            self._go(ctx, fwd)
        elif code == o.PUSH_ME:
            behind = OPPOSITE[fwd]
            if ctx.contact_changed(fwd):
                self._clear_ahead(ctx)
            if ctx.touching(behind) and not ctx.touching(fwd):
                if not ctx.asking(behind, o.PUSH_REQUEST):
                    ctx.ask(behind, o.PUSH_REQUEST)
            else:
                ctx.cancel(behind, o.PUSH_REQUEST)
        elif code == o.AHEAD:
            a, b = OPPOSITE[self.side], OPPOSITE[self.up]
            if ctx.can_move(a):
                self._go(ctx, a)
            else:
                self._go(ctx, b)
        elif code == o.WAIT_PULL:
            if ctx.touching(OPPOSITE[fwd]):
                self._go(ctx, fwd, PULL)
        elif code == o.FORWARD_PULL:
            if ctx.touching(OPPOSITE[fwd]):
                self._go(ctx, fwd, PULL)
            else:
                self._go(ctx, fwd)
        elif code == o.GOTO or code == o.GOTO_ENTER:
            self._go(ctx, self.face)
        elif code == o.ENTER:
            self._go(ctx, fwd)

    def _clear_ahead(self, ctx) -> None:
        """In the path space of a true-frontend, a module ahead of this one (one
        that was on its way by an older order when the direction changed) is
        handed this L-group's order for what stands ahead: move in front of an
        L-child (paper, Propositions 8 and 17)."""
        fwd = self.fwd
        if ctx.touching(fwd):
            body = o.order(o.AHEAD, fwd, self.side, self.up, 0, self.rev)
            ctx.ask(fwd, o.MOVE_DIRECTION, body)
        else:
            ctx.cancel(fwd, o.MOVE_DIRECTION)

    def _go(self, ctx, face: int, kind: str = SLIDE) -> None:
        why = ctx.why_not(face, kind)
        if why is None:
            ctx.move(face, kind)
            self.moving = True
            ctx.stay_awake()
        elif why is not OCCUPIED and why is not NOTHING_TO_PULL:
            # A contact change will not tell me when this becomes possible: look again.
            ctx.stay_awake()
