"""The L-MAIN role (paper, Algorithms 3 and 5).

The L-main owns its L-group's status and decisions:

* at the front (Algorithm 5 and Theorem 1): an alt-frontend completes its
  L-children, then takes the true-frontend status from the L-group behind it
  (STOP-BEING-FRONTEND / BECOME-TRUE-FRONTEND); a true-frontend starts a new
  L-group ahead (INIT-LMAIN) only once it is complete and stands on the ground or
  on a complete column (every L-group below it is complete), and the column to
  its left is complete too: assembly goes bottom-up and sideways.  A front
  L-group learns that from below and from the left: once it is complete and its
  own column below is, it tells the L-groups above and to its right (ASM-READY);
* at the back: once the L-group above and the one to its right have started to
  disassemble (DIS-READY), it checks the spaces behind L-child-2, itself and
  L-child-1 (and the path space) in that order, tells the L-groups below and to
  its left (DIS-READY), and hands its backend status to the L-group ahead
  (BECOME-BACKEND), whose reply turns it free;
* it re-initialises both L-children (INIT-LCHILD) whenever its status changes.
"""

from __future__ import annotations

from ..physics.lattice import OPPOSITE
from ..runtime.actor import Role
from . import orders as o
from .lchild import direct

# Phases of a backend L-main.
B_WAIT, B_CHECK_CHILD2, B_CHECK_SELF, B_CHECK_CHILD1, B_CLEAR, B_TELL, B_HANDOVER = range(1, 8)
# Phases of a frontend L-main.
F_ASKED = 1  # true-frontend: asked the module ahead to become an L-main

V_ACK, H_ACK = 1, 2


class LMain(Role):
    __slots__ = ("fwd", "side", "up", "status", "flags", "acks", "phase", "dirty")
    name = "lmain"

    def __init__(
        self, fwd: int, side: int, up: int, status: int, flags: int, initialized: bool = False
    ) -> None:
        self.fwd = fwd
        self.side = side
        self.up = up
        self.status = status
        self.flags = flags
        self.acks = V_ACK | H_ACK if initialized else 0
        self.phase = B_WAIT if status == o.BACKEND else 0
        self.dirty = True

    # -- the L-children -----------------------------------------------------------------
    def _init_children(self, ctx) -> None:
        self.acks = 0
        frame = (self.status, self.fwd, self.side, self.up)
        ctx.ask(self.up, o.INIT_LCHILD, (o.LCHILD1, *frame))
        ctx.ask(self.side, o.INIT_LCHILD, (o.LCHILD2, *frame))

    def _set_status(self, ctx, status: int) -> None:
        self.status = status
        self.phase = B_WAIT if status == o.BACKEND else 0
        self.dirty = True
        self._init_children(ctx)
        ctx.stay_awake()

    def on_start(self, ctx) -> None:
        if self.acks != V_ACK | H_ACK:
            self._init_children(ctx)
        ctx.stay_awake()

    # -- messages -----------------------------------------------------------------------
    def on_question(self, ctx, face, kind, body):
        up, side, fwd = self.up, self.side, self.fwd
        if kind == o.DIS_READY:
            if face == up:
                self.flags |= o.DIS_UP
            elif face == side:
                self.flags |= o.DIS_SIDE
            else:
                return None
            ctx.stay_awake()
            return ()
        if kind == o.ASM_READY:
            if face == OPPOSITE[up]:
                self.flags |= o.ASM_BELOW
            elif face == OPPOSITE[side]:
                self.flags |= o.ASM_LEFT
            else:
                return None
            ctx.stay_awake()
            return ()
        if kind == o.STOP_BEING_FRONTEND and face == fwd:
            if self.status == o.TRUE_FRONT:
                self._set_status(ctx, o.MIDDLE)
            return ()
        if kind == o.BECOME_BACKEND and face == OPPOSITE[fwd]:
            if self.status == o.MIDDLE:
                self._set_status(ctx, o.BACKEND)
                return ()
            if self.status == o.BACKEND or self.status == o.BACKEND_CLEAR:
                return ()
            return None  # a frontend cannot take the backend status
        if kind == o.MOVE_DIRECTION and face == fwd:
            # The new backend ahead directs this module: it accepted the handover.
            if self.phase == B_HANDOVER:
                from .free import Free

                ctx.become(Free(*body))
                return ()
            return None
        return None

    def on_reply(self, ctx, face, kind, body):
        if kind == o.INIT_LCHILD:
            self.acks |= V_ACK if face == self.up else H_ACK
        elif kind == o.STOP_BEING_FRONTEND:
            # BECOME-TRUE-FRONTEND: the L-group behind gave up its frontend status.
            if self.status == o.ALT_FRONT:
                self._set_status(ctx, o.TRUE_FRONT)
        elif kind == o.INIT_LMAIN:
            pass  # the new L-main ahead will take the frontend status from us
        elif kind == o.READY_TO_DIS:
            ok = body[0] == 1
            if self.phase == B_CHECK_CHILD2 and face == self.side and ok:
                self.phase = B_CHECK_SELF
            elif self.phase == B_CHECK_CHILD1 and face == self.up and ok:
                self.phase = B_CLEAR
        elif kind == o.BECOME_BACKEND:
            # BECOME-FREE: the L-group ahead is the backend now.
            from .free import Free

            ctx.become(Free())
            return
        ctx.stay_awake()

    def _tell_disassembly(self, ctx) -> None:
        """The spaces behind are clear: the L-children learn it, and the L-groups
        below and to the left may start their own disassembly."""
        self.status = o.BACKEND_CLEAR
        self._init_children(ctx)
        if self.flags & o.HAS_BELOW:
            ctx.ask(OPPOSITE[self.up], o.DIS_READY)
        if self.flags & o.HAS_LEFT:
            ctx.ask(OPPOSITE[self.side], o.DIS_READY)

    # -- decisions ----------------------------------------------------------------------
    def watched(self) -> int:
        """The faces whose contact changes matter to this L-main now."""
        status = self.status
        if status == o.TRUE_FRONT:
            return 1 << self.fwd  # a module arriving ahead
        if status == o.BACKEND:
            return 1 << OPPOSITE[self.fwd]  # modules behind, to direct and to wait for
        if self.phase == B_TELL:
            return 1 << OPPOSITE[self.up] | 1 << OPPOSITE[self.side]  # relays leaving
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
        complete = self.acks == V_ACK | H_ACK
        flags = self.flags
        if status == o.TRUE_FRONT or status == o.ALT_FRONT:
            if not complete:
                return
            if flags & o.ASM_BELOW and not flags & o.ASM_TOLD:
                # This column is complete up to here: the L-group above may build
                # ahead of itself, and so may the one to the right.
                if flags & o.HAS_ABOVE:
                    ctx.ask(self.up, o.ASM_READY)
                if flags & o.HAS_RIGHT:
                    ctx.ask(self.side, o.ASM_READY)
                self.flags = flags = flags | o.ASM_TOLD
            if status == o.TRUE_FRONT:
                # A new L-group ahead, once a module stands there and this L-group
                # rests on complete columns below and to its left (paper, Theorem 1:
                # at most one new L-group hangs off the front of a tunnel).
                if (
                    self.phase == 0
                    and flags & o.ASM_BELOW
                    and flags & o.ASM_LEFT
                    and ctx.touching(self.fwd)
                ):
                    nb = flags & o.NEIGHBOURS
                    ctx.ask(self.fwd, o.INIT_LMAIN, (self.fwd, self.side, self.up, nb))
                    self.phase = F_ASKED
            else:
                behind = OPPOSITE[self.fwd]
                if not ctx.asking(behind, o.STOP_BEING_FRONTEND):
                    ctx.ask(behind, o.STOP_BEING_FRONTEND)
        else:
            self._backend(ctx, complete, dirty)

    def _backend(self, ctx, complete: bool, dirty: bool) -> None:
        behind = OPPOSITE[self.fwd]
        phase = self.phase
        # Modules behind the L-main go behind L-child-1 (up).
        goto_up = o.order(o.GOTO, self.fwd, self.side, self.up, self.up)
        direct(ctx, behind, goto_up if self.status == o.BACKEND else None, dirty)
        if phase == B_WAIT:
            if complete:
                self.phase = phase = B_CHECK_CHILD2
        if phase == B_CHECK_CHILD2:
            if not ctx.asking(self.side, o.READY_TO_DIS):
                ctx.ask(self.side, o.READY_TO_DIS)
        elif phase == B_CHECK_SELF:
            if not ctx.touching(behind):
                self.phase = phase = B_CHECK_CHILD1
        if phase == B_CHECK_CHILD1:
            if not ctx.asking(self.up, o.READY_TO_DIS):
                ctx.ask(self.up, o.READY_TO_DIS)
        elif phase == B_CLEAR:
            # Clear behind: disassemble once the L-groups above and to the right
            # have started (disassembly goes top-down and sideways).
            if self.flags & o.DIS_UP and self.flags & o.DIS_SIDE:
                self.phase = phase = B_TELL
                self._tell_disassembly(ctx)
                ctx.watch(self.watched())
        elif phase == B_TELL:
            below, left = OPPOSITE[self.up], OPPOSITE[self.side]
            # A relay that is gone has delivered: its L-group only breaks up after
            # it heard DIS-READY (the reply may have been lost on the way).
            for face in (below, left):
                if not ctx.touching(face):
                    ctx.cancel(face, o.DIS_READY)
            if (
                complete
                and not ctx.asking(below, o.DIS_READY)
                and not ctx.asking(left, o.DIS_READY)
            ):
                ctx.ask(self.fwd, o.BECOME_BACKEND)
                self.phase = B_HANDOVER
