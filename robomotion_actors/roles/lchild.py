"""The L-CHILD role (paper, Algorithm 6).

L-child-1 stands above its L-main; L-child-2 beside it.  Both answer their
L-main's READY-TO-DIS checks, relay the questions between L-groups (L-child-1
vertically, L-child-2 sideways): DIS-READY from their L-main outwards (nobody
there is an answer: no L-group to wait for), ASM-READY from outside to their
L-main; each keeps the last answer it passed on, by count of reversals.  Each
tells its L-main, in its reply to INIT-LCHILD (asked at every change of status),
whether a module touches it outward: what the L-main knows of the L-groups above
and to its side at the back (docs/neighbours.md).  They direct the free modules
behind a backend L-group or ahead of a true-frontend one.  L-child-1 also gives
the orders to the free module in the path space.
"""

from __future__ import annotations

from ..physics.lattice import OPPOSITE
from ..runtime.actor import MOVED, PULLED, PUSHED, Role
from . import orders as o


class LChild(Role):
    __slots__ = (
        "status", "fwd", "side", "up", "p_clear", "dirty", "dis_yes", "asm_yes", "relaying", "rev",
    )  # fmt: skip
    name = "lchild"
    child = 0

    def __init__(self, status: int, fwd: int, side: int, up: int, rev: int = 0) -> None:
        self.rev = rev  # the L-group's count of reversals (stamped on the orders given)
        self.status = status
        self.fwd = fwd
        self.side = side
        self.up = up
        self.p_clear = -1  # the path-space module's last answer to BACK-CLEAR (-1: none)
        self.dirty = True  # the status changed: give every order again
        self.dis_yes = -1  # the count of reversals of the last DIS-READY answer passed on
        self.asm_yes = -1  # the same for ASM-READY
        self.relaying = 0  # counts of reversals of the questions being relayed (see _relay)

    # Faces, in the L-group's frame (subclasses fix them).
    def to_main(self) -> int: ...
    def to_path(self) -> int: ...
    def outward(self) -> int: ...

    def on_start(self, ctx) -> None:
        self.dirty = True
        ctx.stay_awake()

    def watched(self) -> int:
        """The faces on which this L-child directs free modules in its status."""
        status = self.status
        mask = 0
        if status == o.BACKEND or status == o.BACKEND_CLEAR:
            mask |= 1 << OPPOSITE[self.fwd]
        elif status == o.TRUE_FRONT:
            mask |= 1 << self.fwd
        return mask

    # -- messages -----------------------------------------------------------------------
    def on_question(self, ctx, face, kind, body):
        if kind == o.INIT_LCHILD and face == self.to_main():
            _, status, fwd, side, up, rev = body
            if rev < self.rev:
                return None  # a late copy from before a reversal (see Free.on_question)
            if status != self.status or fwd != self.fwd or rev != self.rev:
                self.rev = rev
                if fwd != self.fwd:  # reversed: what is being relayed was meant for before
                    ctx.cancel(self.outward(), o.DIS_READY)
                    ctx.cancel(self.to_main(), o.ASM_READY)
                self.status, self.fwd, self.side, self.up = status, fwd, side, up
                self.dirty = True
                self.path_orders(ctx, True)
                ctx.stay_awake()
            return self.acknowledge(ctx)
        if kind == o.DIS_READY:
            # The L-main asks whether the L-group beyond has started to come apart.
            if face != self.to_main():
                return None
            rev = body[0]
            outer = self.outward()
            if self.dis_yes == rev or not ctx.touching(outer):
                return (rev,)
            self._relay(ctx, outer, o.DIS_READY, rev, 0)
            return None
        if kind == o.ASM_READY:
            # The L-group beyond asks whether this column is complete.
            if face != self.outward():
                return None
            rev = body[0]
            if self.asm_yes == rev:
                return (rev,)
            self._relay(ctx, self.to_main(), o.ASM_READY, rev, 16)
            return None
        if kind == o.REVERSE_DIRECTION:
            return ()  # not an L-main: nothing to reverse
        if kind == o.JUNCTION:
            from .turn import child_question

            return child_question(self, ctx, face, body)
        if kind == o.BECOME_FREE and face == OPPOSITE[self.fwd]:
            # The L-child behind, taken apart, asks for its way into the tunnel.
            return self.behind_order() if self.is_back() else None
        if kind == o.READY_TO_DIS and face == self.to_main():
            return self.ready_to_dis(ctx, not body or body[0] == 1)
        if kind == o.MOVE_DIRECTION:
            if face == self.fwd:
                # A backend L-group ahead frees this module: only once this
                # L-group has found the spaces behind it clear.
                if self.status != o.BACKEND_CLEAR:
                    return None
                from .free import Free

                ctx.become(Free(*body))
                return ()
            return ()  # an order meant for a free module that this one no longer is
        return None

    def _relay(self, ctx, face: int, kind: int, rev: int, shift: int) -> None:
        """Pass a question on (once: its asker repeats it), again if it comes with another
        count of reversals than the one being passed on (the other one means nothing now)."""
        asked = self.relaying >> shift & 0xFFFF
        if not ctx.asking(face, kind) or asked != (rev & 0xFFFF):
            ctx.ask(face, kind, (rev,))
            self.relaying = self.relaying & ~(0xFFFF << shift) | (rev & 0xFFFF) << shift

    def on_tell(self, ctx, face, kind, body):
        """Hints between L-groups, passed on at once: DIS-READY from outside in,
        ASM-READY from the L-main out (the questions remain the rule)."""
        if kind == o.DIS_READY and face == self.outward():
            self.dis_yes = body[0]
            ctx.tell(self.to_main(), kind, body)
        elif kind == o.ASM_READY and face == self.to_main():
            self.asm_yes = body[0]
            ctx.tell(self.outward(), kind, body)

    def on_moved(self, ctx, how):
        """Pulled (or pushed) out of its place by a free module that took it for one of
        its own (after a reversal, stragglers meet L-groups where none stood): it is not
        in its L-group any more, and becomes free where it now is."""
        if how == MOVED or how == PUSHED or how == PULLED:
            from .free import Free

            ctx.become(Free(rev=self.rev))

    def on_reply(self, ctx, face, kind, body):
        if kind == o.JUNCTION:
            from .turn import level_reply

            level_reply(self, ctx, face, body)
        elif kind == o.BACK_CLEAR:
            self.p_clear = body[0]
        elif kind == o.DIS_READY and face == self.outward():
            self.dis_yes = body[0]
        elif kind == o.ASM_READY and face == self.to_main():
            self.asm_yes = body[0]
        elif kind == o.BECOME_FREE and face == self.fwd and self.status == o.BACKEND_CLEAR:
            from .free import Free

            ctx.become(Free(*body))

    def is_back(self) -> bool:
        return self.status == o.BACKEND or self.status == o.BACKEND_CLEAR

    def ready_to_dis(self, ctx, final: bool = True) -> tuple | None:
        return (0 if ctx.touching(OPPOSITE[self.fwd]) else 1,)

    # -- directing free modules -----------------------------------------------------------
    def on_tick(self, ctx):
        dirty = self.dirty
        if not dirty and not ctx.changes & self.watched():
            return
        self.dirty = False
        status = self.status
        if dirty:
            # Arrivals matter (a module to direct); departures need no action.
            ctx.watch(self.watched(), 0)
            # A BACK-CLEAR answer kept from another status no longer holds (one kept from a
            # backend's check before a reversal, consumed by the next check: a module on its
            # way in behind the path space was left out, cut off: box 8 x 8 x 8, reversed,
            # turned right, reversed, asynchronous, drop 0.3, seed 1).
            self.p_clear = -1
        fwd = self.fwd
        behind = OPPOSITE[fwd]
        if status == o.BACKEND or status == o.BACKEND_CLEAR:
            if ctx.touching(behind):
                self.p_clear = -1  # routed behind the path space next: asked again
            direct(ctx, behind, self.behind_order(), dirty)
        else:
            direct(ctx, behind, None, dirty)
        if status == o.BACKEND_CLEAR:
            # Taken apart: the L-child ahead gives the way in (its MOVE-DIRECTION may
            # have come, and been refused, before this L-group learnt its status).
            if not ctx.asking(fwd, o.BECOME_FREE):
                ctx.ask(fwd, o.BECOME_FREE)
        else:
            ctx.cancel(fwd, o.BECOME_FREE)
        if status == o.TRUE_FRONT:
            direct(ctx, fwd, self.ahead_order(), dirty)
        else:
            direct(ctx, fwd, None, dirty)
        self.path_orders(ctx, dirty)

    def behind_order(self) -> tuple: ...
    def ahead_order(self) -> tuple: ...

    def path_orders(self, ctx, dirty: bool) -> None:
        """Orders for the path space (L-child-1 only)."""

    def acknowledge(self, ctx) -> tuple | None:
        """The reply to INIT-LCHILD (``None``: not yet): what touches this L-child outward."""
        return self.report(ctx)

    def report(self, ctx) -> tuple:
        """Does a module touch this L-child outward (L-child-1: up; L-child-2: to the side)?
        Sensed as the L-main's status changes, and told it in the reply to INIT-LCHILD
        (docs/neighbours.md)."""
        return (1 if ctx.touching(self.outward()) else 0,)


def direct(ctx, face: int, body: tuple | None, dirty: bool) -> None:
    """Keep ``body`` as the order of whichever module is on ``face``: ask it when a
    module arrives there or the order changes; stop when there is none."""
    if body is None or not ctx.touching(face):
        ctx.cancel(face, o.MOVE_DIRECTION)
    elif dirty or ctx.contact_changed(face):
        ctx.ask(face, o.MOVE_DIRECTION, body)


class LChild1(LChild):
    """Above the L-main; directs the path space; relays vertically."""

    __slots__ = ()
    name = "lchild1"
    child = o.LCHILD1

    def to_main(self) -> int:
        return OPPOSITE[self.up]

    def to_path(self) -> int:
        return self.side

    def outward(self) -> int:
        return self.up

    def behind_order(self) -> tuple:
        # Behind L-child-1: go behind the path space, then into the tunnel.
        return o.order(o.GOTO_ENTER, self.fwd, self.side, self.up, self.side, self.rev)

    def ahead_order(self) -> tuple:
        # Ahead of L-child-1: go ahead of the L-main (down).
        return o.order(o.GOTO, self.fwd, self.side, self.up, OPPOSITE[self.up], self.rev)

    def watched(self) -> int:
        mask = LChild.watched(self)
        if self.status != o.ALT_FRONT:
            mask |= 1 << self.side  # the path space
        return mask

    def path_orders(self, ctx, dirty: bool) -> None:
        status = self.status
        if status == o.MIDDLE:
            code = o.FORWARD
        elif status == o.TRUE_FRONT:
            code = o.PUSH_ME
        elif status == o.BACKEND:
            code = o.WAIT_PULL
        elif status == o.BACKEND_CLEAR:
            code = o.FORWARD_PULL
        elif status == o.TURN_HOLD:
            code = o.HOLD
        else:  # an alt-frontend moves no free module
            code = o.NONE
        body = o.order(code, self.fwd, self.side, self.up, 0, self.rev) if code else None
        direct(ctx, self.side, body, dirty)

    def acknowledge(self, ctx) -> tuple | None:
        # Before its L-group breaks up, the module in the path space must have
        # heard that it may go forward: it would wait for a pull forever.
        if self.status == o.BACKEND_CLEAR and ctx.asking(self.side, o.MOVE_DIRECTION):
            return None
        if self.status == o.TURN_HOLD and (
            not ctx.touching(self.side) or ctx.asking(self.side, o.MOVE_DIRECTION)
        ):
            return None  # a turn: not before a path module is there and holds
        return self.report(ctx)

    def ready_to_dis(self, ctx, final: bool = True) -> tuple | None:
        """Clear behind this module, and behind the path space (checked last,
        through the module in the path space).  With nobody in the path space
        (after a reversal: the tunnel's free modules may all be at its other
        end), nothing is on its way in behind it either: a module behind the
        path space is one that was routed there from behind this L-child, whose
        place is checked first, or one pushed out ahead of a true-frontend, which
        leaves the one that pushed it in the path space."""
        behind = OPPOSITE[self.fwd]
        path = self.side
        if ctx.touching(behind):
            self.p_clear = -1
            return (0,)
        if not ctx.touching(path):
            self.p_clear = 1
        if self.p_clear < 0:
            if not ctx.asking(path, o.BACK_CLEAR):
                ctx.ask(path, o.BACK_CLEAR, (self.fwd,))
            return None
        answer, self.p_clear = self.p_clear, -1
        if answer and final and self.status == o.BACKEND:
            # Clear behind stays clear (paper, Proposition 4): the path module may
            # go forward now, long before the L-group breaks up.
            self.status = o.BACKEND_CLEAR
            self.path_orders(ctx, True)
            self.dirty = True
            ctx.stay_awake()
        return (answer,)


class LChild2(LChild):
    """Beside the L-main; relays sideways."""

    __slots__ = ()
    name = "lchild2"
    child = o.LCHILD2

    def to_main(self) -> int:
        return OPPOSITE[self.side]

    def to_path(self) -> int:
        return self.up

    def outward(self) -> int:
        return self.side

    def behind_order(self) -> tuple:
        # Behind L-child-2: go behind the L-main.
        return o.order(o.GOTO, self.fwd, self.side, self.up, OPPOSITE[self.side], self.rev)

    def ahead_order(self) -> tuple:
        # Ahead of L-child-2: go ahead of the L-main.
        return o.order(o.GOTO, self.fwd, self.side, self.up, OPPOSITE[self.side], self.rev)


def make_lchild(body: tuple) -> LChild:
    """The L-child an INIT-LCHILD body describes."""
    child, status, fwd, side, up, rev = body[:6]
    if child == o.LCHILD_TEMP:
        from .turn import TempChild

        return TempChild(status, fwd, side, up, rev, body[6])
    cls = LChild1 if child == o.LCHILD1 else LChild2
    return cls(status, fwd, side, up, rev)
