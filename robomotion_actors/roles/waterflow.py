"""The WATERFLOW role: the surface-flow baseline of the paper's sections 2 and 4.1.

Modules at the back of the robot slide up, travel across the top and slide down the
front to become the new front ("cluster flow"; Butler et al.).  It is the baseline of
the paper's figure 6: gravity-blind, it keeps no support columns, so its stability
violations are one of its results.  Unlike Robomotion it uses convex transitions
(SPEC 2, ``convex_transitions = true``), and every module keeps its ``y``: each slice
``y = const`` flows on its own, leaning on its neighbours for surfaces.

A module is in one of four states, and acts on what it senses and on what its
neighbours answer, never on positions:

- ``BODY``: part of the robot.  It starts to flow when nothing touches its back face
  (``-x``): it is then at the back of the robot.
- ``FLOW``: going forward.  In order: turn down over an edge ahead (convex, pivot
  below) and start descending; slide ``+x`` riding on a module; or, if a module is ahead,
  ask it (a ``STATUS`` question) whether it is a wall to climb or a flowing module to
  queue behind.  A wall answers how to climb it: ``SLIDE`` up beside it when the module
  on top of it is part of the wall too, ``HOP`` over its top edge (convex, pivot ahead)
  when nothing is on top of it; it stays silent while a flowing module is on top of it
  (that one moves on first).  A flowing module climbs only with its back face free: a
  module behind it may lean on it, so it lets that one climb over it first (and tells
  it, should it have taken it for a queue).
- ``DOWN``: after an edge, slide ``-z`` down the front as far as possible, then
  settle as ``BODY``.

To answer ``SLIDE`` or ``HOP``, a wall needs to know what is on top of it: it asks
that module (the same question on its top face: ``WALL`` or ``FLOWING``), and keeps
the answer until the contact on its top face changes.  Modules move only forward, up
and down, so every module's ``x`` only grows and no two modules wait on each other.
"""

from __future__ import annotations

from protocols.messages import Kind

from ..physics.lattice import NX, NZ, PX, PZ
from ..physics.rules import (
    BELOW_GROUND,
    CONVEX,
    CONVEX_DISABLED,
    CORNER_BLOCKED,
    NO_PIVOT,
    NO_SURFACE,
    NOT_PERPENDICULAR,
    OCCUPIED,
    SLIDE,
)
from ..runtime.actor import MOVED, Role

STATUS = int(Kind.STATUS)

# States.
BODY, FLOW, DOWN = 0, 1, 2
STATE_NAMES = ("body", "flow", "down")

# What a module knows of the module ahead (``advice``): nothing yet, or its answer.
UNKNOWN, QUEUE, CLIMB_SLIDE, CLIMB_HOP = 0, 1, 2, 3
ADVICE_NAMES = ("unknown", "queue", "slide", "hop")
# What a module knows of the module on top of it (``above``), from that one's answer.
WALL, FLOWING = 1, 2
# A tell on the back face: "I am a wall now; ask me again".
REASK = 1

# The last move asked for (``last``), to know what a grant means.
NO_MOVE, FORWARD, OVER, UP, HOP, FALL = range(6)

_PX, _NX, _PZ, _NZ = 1 << PX, 1 << NX, 1 << PZ, 1 << NZ
ALL_FACES = 0x3F

# Denials that only a change of occupancy around the module can lift (anything else,
# such as a target reserved by a slow move, passes by itself: look again next turn).
_STATIC = frozenset(
    {
        OCCUPIED,
        NO_SURFACE,
        BELOW_GROUND,
        NO_PIVOT,
        CORNER_BLOCKED,
        NOT_PERPENDICULAR,
        CONVEX_DISABLED,
    }
)


class Waterflow(Role):
    __slots__ = ("state", "advice", "above", "below", "last", "fresh")
    name = "waterflow"

    def __init__(self) -> None:
        self.state = BODY
        self.advice = UNKNOWN  # the module ahead, as it answered
        self.above = 0  # the module on top: WALL, FLOWING or 0 (not known)
        self.below = 0  # the same of the module under me, while I come down
        self.last = NO_MOVE
        self.fresh = 0  # faces whose answer arrived in this turn (newer than any change)

    # -- what the neighbours know ----------------------------------------------------------
    def on_start(self, ctx) -> None:
        # The start configuration is all body: whatever is on top is wall.
        self.above = WALL if ctx.touching(PZ) else 0
        ctx.watch(0, _NX)

    def _refresh(self, ctx) -> None:
        """Forget what a contact change made out of date (not answers newer than it)."""
        stale = ctx.changes & ~self.fresh
        if stale & _PX:
            self.advice = UNKNOWN
        if stale & _PZ:
            self.above = 0
        if stale & _NZ:
            self.below = 0

    def on_question(self, ctx, face, kind, body):
        if kind != STATUS:
            return None
        self._refresh(ctx)
        if face == NZ or face == PZ:
            # From the module below: am I part of its wall?  From the module above,
            # coming down: have I settled, or at least stopped at a wall?
            return (WALL if self._is_wall(ctx) else FLOWING,)
        if face != NX:
            return None
        # From the module behind: how to get past me.
        if not self._is_wall(ctx):
            if self.state == FLOW and self.advice == UNKNOWN and ctx.touching(PX):
                return None  # I do not know yet whether I queue or climb
            return (QUEUE,)
        if not ctx.touching(PZ):
            return (CLIMB_HOP,)
        if self.above == WALL:
            return (CLIMB_SLIDE,)
        # A flowing module on top of me (it moves on first; it may also settle there),
        # or not known yet: ask it, and answer when asked again.
        if not ctx.asking(PZ, STATUS):
            ctx.ask(PZ, STATUS)
        return None

    def _is_wall(self, ctx) -> bool:
        """Will I stay where I am?  Only with a module behind me (one with nothing
        behind it is at the back, and flows, or will at its next turn) and only as
        body, or flowing but stopped at a wall of my own (I let the module behind me
        climb over me first)."""
        if not ctx.touching(NX):
            return False
        return self.state == BODY or (
            self.state == FLOW and self.advice in (CLIMB_SLIDE, CLIMB_HOP)
        )

    def on_reply(self, ctx, face, kind, body):
        if kind != STATUS or not body:
            return
        if face == PZ:
            self.above = body[0]
            self.fresh |= _PZ
        elif face == NZ:
            self.below = body[0]
            self.fresh |= _NZ
        elif face == PX:
            self.advice = body[0]
            self.fresh |= _PX

    def on_tell(self, ctx, face, kind, body):
        if kind == STATUS and face == PX and body == (REASK,) and self.advice == QUEUE:
            self.advice = UNKNOWN
            self.fresh &= ~_PX

    # -- moving ----------------------------------------------------------------------------
    def on_moved(self, ctx, how):
        if how == MOVED:
            if self.last == OVER:
                self.state = DOWN
            self.advice = UNKNOWN
            self.above = self.below = 0
        self.last = NO_MOVE
        ctx.stay_awake()

    def on_tick(self, ctx):
        self._refresh(ctx)
        self.fresh = 0
        if ctx.requested:
            return
        state = self.state
        if state == BODY:
            if ctx.touching(NX):
                ctx.watch(0, _NX)
                return
            self.state = FLOW
            self.advice = UNKNOWN
        if state == DOWN:
            self._down(ctx)
        else:
            self._flow(ctx)

    def _flow(self, ctx) -> None:
        # Over an edge ahead first (around the module below, towards +x): where that
        # is possible, a slide forward could only lean on the neighbouring slices.
        over = ctx.why_not(NZ, CONVEX, PX)
        if over is None:
            self._go(ctx, OVER, NZ, CONVEX, PX)
            return
        # Forward only riding on a module: never off along the bare ground.
        forward = ctx.why_not(PX) if ctx.touching(NZ) else NO_SURFACE
        if forward is None:
            self._go(ctx, FORWARD, PX)
            return
        if not ctx.touching(PX):
            # Nothing ahead, and no way on from here (no surface, no edge): wait for
            # a change around me.
            self._wait(ctx, ALL_FACES, forward, over)
            return
        advice = self.advice
        if advice == UNKNOWN:
            if not ctx.asking(PX, STATUS):
                ctx.ask(PX, STATUS)
            return  # (an open question brings another turn)
        if advice == QUEUE:
            ctx.watch(0, _PX | _NZ)
            return
        # A wall ahead.  A module behind me may lean on me: it climbs over me first.
        if ctx.touching(NX):
            ctx.tell(NX, STATUS, (REASK,))
            ctx.watch(0, _NX | _PX)
            ctx.stay_awake()
            return
        if advice == CLIMB_HOP:
            why = ctx.why_not(PX, CONVEX, PZ)  # around the top edge ahead, upwards
            if why is None:
                self._go(ctx, HOP, PX, CONVEX, PZ)
                return
        else:
            why = ctx.why_not(PZ)
            if why is None:
                self._go(ctx, UP, PZ)
                return
        if ctx.touching(PZ):
            ctx.watch(0, _PZ | _PX)  # a module on top of me goes first
        else:
            self.advice = UNKNOWN  # the wall changed under its top: ask again
            ctx.stay_awake()

    def _down(self, ctx) -> None:
        why = ctx.why_not(NZ)
        if why is None:
            self._go(ctx, FALL, NZ)
            return
        if why not in _STATIC:
            ctx.stay_awake()
            return
        if why == OCCUPIED and self.below != WALL:
            # A module below me: settle on it only once it has stopped (it may be on
            # its way down still, its move not done yet); ask until it has.
            if not ctx.asking(NZ, STATUS):
                ctx.ask(NZ, STATUS)
            return
        # On the ground, on a settled module, or hanging with no surface: my place.
        self.state = BODY
        self.advice = UNKNOWN
        self.above = self.below = 0
        ctx.watch(0, _NX)
        if not ctx.touching(NX):
            ctx.stay_awake()

    def _go(self, ctx, what: int, face: int, kind: str = SLIDE, b: int | None = None) -> None:
        self.last = what
        if ctx.move(face, kind, b) is not None:
            self.last = NO_MOVE
        ctx.stay_awake()

    def _wait(self, ctx, faces: int, *reasons: str | None) -> None:
        if any(r is not None and r not in _STATIC for r in reasons):
            ctx.stay_awake()
        else:
            ctx.watch(faces)

    def describe(self) -> str:
        """The state in words (for tests and reports)."""
        return f"{STATE_NAMES[self.state]}, ahead: {ADVICE_NAMES[self.advice]}"
