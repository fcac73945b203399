"""CHANGE-DIRECTION: the roles of a turn junction (paper, sections 3.6 and 7.3; docs/turns.md).

Built so far: a robot one tunnel wide (no L-group above, below or beside), turning toward its
L-groups' ``side`` (facing ``+x`` with ``+z`` up and the L-children-2 at ``+y``: a left turn)
or away from it (a right turn, at the end).  Old frame ``(ofwd, oside, up)``, new frame
``(nfwd, nside, up)`` with ``nfwd = oside`` (left) or ``-oside`` (right) and ``nside = ofwd``.
With the true-frontend ``Y`` at slice ``X+2`` and the L-group ``R0`` behind it at ``X+1``
(docs/turns.md's table), a left turn:

1. The controller's CHANGE-DIRECTION reaches the frontend L-mains (the others ignore it; every
   L-main that acted on it, or was made after, acknowledges it): a true- or alt-frontend takes
   it as *pending* (handed on in INIT-LMAIN), and the turn is taken at the next front
   hand-over.  Deciding at once does not work: a module is almost always already pushed out
   ahead of the true-frontend while the hold below is being set up.
2. The alt-frontend ``Y`` with the turn pending, complete, asks STOP-BEING-FRONTEND with the
   turn in its body; the true-frontend ``R0`` behind it becomes a middle L-group whose L-child-1
   gives its path module HOLD instead of FORWARD (:func:`hold`; answered only by a module not on
   its way out), so nobody is ever pushed out of ``Y``'s path space, which holds at most one
   module that cannot go AHEAD (both ways taken) or none.  ``Y``, now the true-frontend, asks
   ``R0`` to BECOME-HEADLESS (question-reply), answered once the hold is in place.
3. ``Y`` asks ``R0`` to COMMIT: ``R0`` becomes :class:`JunctionG` (still the old frame's L-main
   of the slice ``G``), which makes its L-child-2 the new row 1's L-main, the **PULLER**
   (:class:`Puller`); ``Y`` makes its L-child-1 the **PUSHER**'s temporary child
   (:class:`Pusher`) and its L-child-2 the new row 1's L-child-2 (the shared child), and
   becomes :class:`Headless` itself (the PUSHER's L-main: the new row 0's L-child-2 to be).
   The PULLER makes ``G``'s held path module its temporary L-child (:class:`TempChild`).
4. The flow: the temporary child pulls each module arriving behind it (``G``'s path space) into
   the corner (the new row 1's path space) once the corner is empty, and the pulled module
   takes its place (the PULLER re-initialises whoever stands there); the path module of the old
   section's backend (WAIT-PULL), or one with a module behind it, is not pulled (that one would
   be cut off): the temporary child slides in alone and it comes by itself; a module in the corner
   with PUSH-ME is pushed out along ``nfwd`` by the PUSHER's temporary child, which slides back;
   the new section's front is then assembled as any front.
5. The old section comes apart as ever; its last L-group hands its backend status to ``G``
   (``JunctionG``, with the PULLER as its L-child-2 and the temporary child as its path module,
   waiting to pull), which directs the modules behind it in the old frame; once ``G`` finds the
   spaces behind it clear, ``R0`` takes the new frame as the new row 0's L-main, a backend,
   and the junction is two ordinary L-groups of the new section.

A right turn: the same eight cells, the new row 0 the new section's true-frontend.  ``R0`` is
:class:`RightG`, the new row 0's L-main and, until the old section is gone, ``G``'s in the old
frame (it takes the backend status from the old section's last L-group and makes ``G``'s checks
itself); its L-child-1 is :class:`DualChild`, in both frames likewise; the PULLER's row is a
middle L-group whose corner module (FORWARD) pushes the new row 0's path module out (there is no
PUSHER's child); once ``G`` is clear, the PULLER's row is the new section's backend.

Two stacked tunnels (box ``a x 2 x 4``): the bottom one decides.  Its alt-frontend ``Y`` with
the turn pending asks the L-main above it, through its L-child-1 (J_LEVEL), to turn at the same
slice: an alt-frontend above that has not yet asked to take the front takes the turn and answers
yes; one that has passed the slice says no, and ``Y`` hands the turn on to the next slice.  An
alt-frontend above that has the turn from the controller does not take the front before the
bottom's word, or before the L-group below it has passed (J_BELOW), so the upper front never runs
ahead of the decision.  Each level then forms its own junction; the junction's L-mains keep their
tunnels above and below (``VERTICAL``) in the new frame, so assembly and disassembly of the new
section wait for the level below and above as in a straight tunnel.

Three or more stacked (box ``a x 2 x 6``, ``a x 2 x 8``): a middle level, asked J_LEVEL, asks the
level above the same before it answers, holding meanwhile: the levels commit from the top down,
the decider last.

Two tunnels side by side (box ``a x 4 x 2``): the outer one (no tunnel toward the new direction)
decides.  Its alt-frontend ``Y`` with the turn pending asks the inner tunnel's L-main at its slice
(J_SIDE, relayed by the L-child-2 between them) to turn 2 slices on; the countdown goes on along
the inner tunnel, L-main to L-main or in INIT-LMAIN, and the one told 0 is the inner tunnel's
``Y``.  An inner alt-frontend with the turn pending and no countdown takes the front only where
the outer tunnel has an L-group at its slice (J_PROBE); for a right turn (the inner tunnel at the
outer one's ``side``, answered by the outer L-child-2) only once that L-group is no longer the
alt-frontend, so that the inner lanes of many side by side do not each lead by a slice while the
outer one decides (eight side by side, eight slices long: no slice with every lane for the
prep).  The inner L-groups from the slice behind the outer ``Y`` on drop their outer
neighbour.  The outer junction's back row takes the backend status of its new section only once
the inner tunnel's old section, beside it, is gone (J_GONE, from the inner junction's ``G``).
In the new frame the two sections are side neighbours (new side ``+x``: the outer one's rows
``HAS_RIGHT``, those the inner front makes ``HAS_LEFT``), so the inner front waits for the outer
columns and the outer back for the inner one.

Two by two tunnels (box ``a x 4 x 4``): the bottom outer one decides, for all four.  Its ``Y``
asks everyone first, committing nobody: the level above (J_LPREP), which asks the inner upper
tunnel (a J_SIDE prep) before it answers; a no, and the slice is passed with nobody told.  Then
it tells the inner bottom tunnel (J_SIDE, which commits only on yes), and only on its yes the
level above (J_LEVEL), which held and so agrees, and tells the inner upper one (J_SIDE), which
held too (:func:`decide_square`, :func:`level_prep`, :func:`side_prep`).

Three or more side by side and grids (any number stacked, up to a hundred and twenty-eight
side by side): lane ``k`` from the outer one turns ``2 k`` slices on (its counts in fields of
eight bits, the only part of the protocol that depends on the size).  A middle lane is
both: told its countdown by the lane outside it, its ``Y`` tells the lane inside it (J_SIDE,
:func:`tell_inward`) before it takes the front.  Before anyone is committed everyone is asked: a
tunnel asked or told from the side that has a tunnel inside it asks that one first (J_GPREP,
:func:`prep_across`, :func:`grid_prep`, which holds the front with a tentative count as the J_SIDE
prep does), and a middle level of the outer column asks the level above it (J_LPREP, and J_LEVEL
then) and the lane inside it at once, and answers once both have (:func:`level_prep`: the prep
takes about as many round trips as the larger of levels and lanes, not their product).  In the
new frame a middle lane's junction waits for the J_GONE of the lane
inside it and sends its own to the lane outside it, and its rows have neighbours on both sides.

A REVERSE-DIRECTION after a turn (its body then carries the count of turns) is held by the
old section and by the junction while it takes the old section in (:func:`holds_reverse`): in
the new section only a backend acts on the controller's, and that exists only once the junction
is gone; it passes the reversal on to the L-mains ahead.  A second turn likewise: after a turn,
only a backend acts on the controller's CHANGE-DIRECTION and passes it on ahead to the front
(:func:`relay_turn`, :func:`turn_question`), which decides with its own frame's ``side``.

After a turn of side-by-side tunnels the same holds; a PULLER that reverses retires its
temporary child (:meth:`Puller._reverse`), ``J_GONE`` goes on across a reversal, and the inner
junction's row with no left neighbour takes the outer tunnel as one once reversed
(``_LEFT_LATER``).

A turn after a reversal needs nothing more: every role here reads its frame from its L-group
(reversed, ``side`` stays: facing ``-x`` a left turn goes away from it, as a first right turn).
So for every shape that turns up to six by six (swept), any request may follow a turn or a
reversal; a reversed alt-frontend of a stacked robot comes apart top-down as any
backend (``LMain._reverse``; docs/turns.md, "Requests around a turn of stacked tunnels").

A right turn's ``R0`` (``RightG``) drops its own junction's JUNCTION answers only while the
old section is behind it; once that is gone it is an ordinary L-main of the new section, and the
answers to a later turn's preps and decisions through it are its own (docs/turns.md, "Requests
around the turns of the larger robots").

A J_GPREP asked from the side is asked on along the L-main's tunnel and across to the lane
inside it at once, and answered once both have (a no ahead at once); a backend passes it on
ahead as a middle L-group does (an inner lane's back can be at the slice asked in a short
robot); and an L-main that has passed on a prep with a larger count (a later slice's) answers
a smaller one no (:func:`grid_prep`; docs/turns.md, "Four or more side by side in a short
robot", "Requests around the turn of six by two: the preps").

After a turn the lanes' ends lie rows apart (lane ``k``'s section begins about ``2 k`` rows
behind the outer one's), and with seven or more a lane may begin past the slice where the next
turn's prep asks it across.  An L-main with L-mains ahead of it that finds nobody of the lane
inside it at its slice (its side touches nobody or a free module, or the L-child-2 between them
answers ``(NOBODY,)``) hands the question across on ahead with its question along (a sixth
element): the L-main ahead asks across at its slice, one slice less on, and its answer is for
both (:func:`grid_prep`; docs/turns.md, "Seven or more side by side: the prep across handed
on").

Not built yet (see docs/turns.md): a turn of more than a hundred and twenty-eight side by
side (the counts' eight bits), refused by the scenario; any request around a turn (after it, or
a turn after a reversal) of seven or more side by side three or more high (eight by four stopped
once at a second turn, with every prep across answered); a turn of a robot two or more high
shorter than its tunnels side by side (twelve by two four and six slices long stopped).
"""

from __future__ import annotations

from ..physics.lattice import OPPOSITE, VECTORS
from ..physics.rules import PULL, PUSH, SLIDE
from ..runtime.actor import MOVED, PULLED, PUSHED, Role
from . import orders as o
from .free import Free
from .lchild import LChild1, LChild2, direct
from .lmain import B_CLEAR, B_WAIT, V_ACK, LMain

# JUNCTION question tags (the first int of the body).
J_RELEASE = 2  # the turn is called off (R0 is no longer held): let the path module go
J_COMMIT = 3  # to R0: become the junction's G
J_ROW1 = 4  # to R0's L-child-2: become the PULLER (new row 1's L-main)
J_PUSHER = 5  # to Y's L-child-1: become the PUSHER's temporary child
J_SHARED = 6  # to Y's L-child-2: become the shared L-child (new row 1's L-child-2)
J_AHEAD = 7  # held in place by an L-group? (an L-group module: 1; a free module: 0)
J_PULL = 8  # to a free module: (0, its order, 1 if nothing is behind it along the face given)
J_FREE = 9  # right turn, to Y's L-child-1: become a free module (the new row 0's path module)
J_DUAL = 10  # right turn, to R0's L-child-1: the new row 0's L-child-1 and G's L-child-1 at once
J_GSTAT = 11  # right turn: G's status in the old frame (to its L-children)
J_END = 12  # right turn: the old section is gone (to G's L-children)
J_LEVEL = 13  # stacked tunnels: the bottom's deciding alt-frontend, through its L-child-1, to
# the L-main above: turn at this slice too? (1: yes, it takes the turn; 0: it has passed it)
J_BELOW = 14  # stacked: an upper alt-frontend expecting a turn, to the L-child-1 below it: your
# L-group's status? (1, status); a free module answers (0, ...)

G_CHECK2, G_SELF, G_CHECK1, G_CLEAR = 1, 2, 3, 4
_RETIRED = -3  # a PULLER's ``gstat`` once it has reversed: an ordinary L-main of its section
# The neighbours a junction L-main keeps in the new frame: the tunnels above and below (a column
# one tunnel wide; they turn at the same slice).
VERTICAL = o.HAS_ABOVE | o.HAS_BELOW  # right turn: G's checks in the old frame

# L-main phases of a turn.
J_HOLD = 9  # R0: its path module holds (asked to become headless)
T_HEADLESS, T_COMMIT = 10, 11  # Y: deciding
T_AGREED, T_PASS = 12, 13  # stacked: an alt-frontend whose level turns here / hands the turn on

# An L-child-1 relaying J_LEVEL keeps the answer above it here (bits of ``relaying`` above the
# two 16-bit counts: 1 asked, 2 yes, 3 no).
_LEVEL_SHIFT = 32


def cross(a: int, b: int) -> int:
    """The face along ``a x b`` (both faces perpendicular)."""
    u, v = VECTORS[a], VECTORS[b]
    w = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    return VECTORS.index(w)


def turned(fwd: int, up: int, turn: int) -> int:
    """The new forward face of a turn (LEFT or RIGHT) facing ``fwd`` with ``up`` up."""
    left = cross(up, fwd)
    return left if turn == o.LEFT else OPPOSITE[left]


def path_code(status: int) -> int:
    """The order of an L-group's path module in ``status`` (as L-child-1 gives it)."""
    if status == o.MIDDLE:
        return o.FORWARD
    if status == o.TRUE_FRONT:
        return o.PUSH_ME
    if status == o.BACKEND:
        return o.WAIT_PULL
    if status == o.BACKEND_CLEAR:
        return o.FORWARD_PULL
    return o.NONE


# -- the deciding frontend (called from LMain) -------------------------------------------------
def may_turn(m: LMain, turn: int) -> bool:
    """May the frontend L-main ``m`` take on this turn (toward its side or away)?  In a column
    of stacked tunnels only the bottommost decides; it tells the one above (J_LEVEL); of two
    side by side, the outer one decides and tells the inner one (J_SIDE)."""
    status = m.status
    if status != o.TRUE_FRONT and status != o.ALT_FRONT:
        return False
    # (A tunnel above the bottom one takes the turn as expected, and turns where the bottom
    # tells it to: J_LEVEL.)
    if status == o.ALT_FRONT and m.phase == 2:  # F_REVERSED
        return False
    nfwd = turned(m.fwd, m.up, turn)
    return nfwd == m.side or nfwd == OPPOSITE[m.side]


def holds_reverse(m: LMain, turns: int) -> bool:
    """A REVERSE-DIRECTION from the controller sent after ``turns`` turns: does the L-main ``m``
    let it wait (not act on it, not acknowledge it: the controller repeats it)?  An L-main of a
    turn's old section (it has acted on fewer turns) or of a junction still taking the old
    section in must: a reversal there would tear the junction.  In the new section only a backend
    acts on it: a backend there exists only once the junction is gone (until then the new
    section ends at the junction), and it passes the reversal on to the L-mains ahead, which
    act on it when asked (question-reply), not before."""
    if m.turn < turns or m.flags & o.JUNCTION_G:
        return True
    return m.status != o.BACKEND and m.status != o.BACKEND_CLEAR


def relay_turn(m: LMain, ctx, body: tuple) -> None:
    """A second (or later) turn from the controller, ``body`` = (count, turn, rev).  Taken at the
    front while the junction of the turn before still takes its old section in, it would make a
    junction beside that one: it is held until that junction is gone.  Only a backend of the
    new section acts on the controller's broadcast (it exists once the junction is gone) and
    passes the turn on to the L-main ahead; the front takes it as pending when it comes from
    behind (:func:`turn_question`)."""
    if m.flags & o.JUNCTION_G or (m.status != o.BACKEND and m.status != o.BACKEND_CLEAR):
        return
    if ctx.touching(m.fwd) and not ctx.asking(m.fwd, o.CHANGE_DIRECTION):
        ctx.ask(m.fwd, o.CHANGE_DIRECTION, body)


def turn_question(m: LMain, ctx, face: int, body: tuple):
    """CHANGE-DIRECTION from the L-main behind (a turn after a turn, on its way to the front): a
    frontend takes it as pending, any other passes it on ahead."""
    if face != OPPOSITE[m.fwd]:
        return None
    count, turn, rev = body
    if count != m.turn + 1 or rev != m.rev or m.flags & o.JUNCTION_G:
        return ()  # acted on already, or asked in another direction: nothing to pass on
    status = m.status
    if status == o.TRUE_FRONT or status == o.ALT_FRONT:
        if m.pending is None and may_turn(m, turn):
            m.pending = (count, turn)
            ctx.stay_awake()
    elif ctx.touching(m.fwd) and not ctx.asking(m.fwd, o.CHANGE_DIRECTION):
        ctx.ask(m.fwd, o.CHANGE_DIRECTION, body)
    return ()


def hold(m: LMain, ctx) -> None:
    """``R0``: a true-frontend asked STOP-BEING-FRONTEND by the alt-frontend ahead, which will
    turn.  It becomes a middle L-group whose path module holds (never FORWARD: nobody is pushed
    out of the new true-frontend's path space), and answers BECOME-HEADLESS once it holds."""
    m.status = o.MIDDLE
    m.phase = J_HOLD
    m.pending = None
    m.dirty = True
    m.acks = 0
    frame = (m.fwd, m.side, m.up, m.rev)
    ctx.ask(m.up, o.INIT_LCHILD, (o.LCHILD1, o.TURN_HOLD, *frame))
    ctx.ask(m.side, o.INIT_LCHILD, (o.LCHILD2, o.MIDDLE, *frame))
    ctx.stay_awake()


def start(m: LMain, ctx) -> None:
    """``Y``: just the true-frontend, with a turn to take: ask ``R0`` to become headless."""
    count, turn = m.pending
    m.phase = T_HEADLESS
    ctx.ask(OPPOSITE[m.fwd], o.BECOME_HEADLESS, (count, turn, m.rev))


def call_off(m: LMain, ctx, release: bool) -> None:
    m.pending = None
    m.phase = 0
    if release:
        ctx.ask(OPPOSITE[m.fwd], o.JUNCTION, (J_RELEASE,))
    ctx.stay_awake()


def deciding_reply(m: LMain, ctx, face: int, kind: int, body: tuple) -> None:
    """Replies to the deciding true-frontend ``Y`` (and to ``Y`` as an alt-frontend asking the
    level above, J_LEVEL)."""
    vertical = face == m.up or face == OPPOSITE[m.up]
    if (
        kind == o.JUNCTION
        and (not vertical or m.flags & _SIDE_WAIT)
        and side_reply(m, ctx, face, body)
    ):
        return
    phase = m.phase
    if kind == o.JUNCTION and face == m.up and m.status == o.ALT_FRONT:
        if m.pending is not None and phase == 0 and body:
            if _side_state(m, _LUP) == 1:  # a grid's middle level: the answer to its J_LPREP
                # (A free module in its L-child-1's place answers with its order: asked again.)
                _set_bits(m, _LUP, 0 if len(body) == 3 else 2 if body[0] == 1 else 3)
            elif _side_state(m, _SQ) == 1:  # two by two: the answer to J_LPREP
                _set_bits(m, _SQ, 2 if body[0] == 1 else 3)
            elif body[0] == 1 or _side_state(m, _SIDE_ASK) == 2:
                # (Two by two: once the inner tunnel is told, the level above held, it turns.)
                m.phase = T_AGREED
            else:
                m.phase = T_PASS
            ctx.stay_awake()
        return
    if kind == o.JUNCTION and face == OPPOSITE[m.up] and m.status == o.ALT_FRONT:
        # J_BELOW: the L-group below has passed this slice (no longer an alt-frontend)
        if m.pending is not None and phase == 0 and len(body) == 2 and body[0] == 1:
            if body[1] != o.ALT_FRONT and not held(m):
                m.phase = T_PASS
        ctx.stay_awake()
        return
    if m.pending is None or face != OPPOSITE[m.fwd]:
        return
    count, turn = m.pending
    if kind == o.BECOME_HEADLESS and phase == T_HEADLESS:
        if (
            body[0] == 1
            and m.status == o.TRUE_FRONT
            and (not ctx.touching(m.fwd) or square_committed(m))
        ):
            m.phase = T_COMMIT
            # No more INIT-LCHILD from here: the junction takes this L-group apart, and a copy
            # still asked after a lost reply would recruit whoever comes into an L-child place
            # next as an L-child of the old frame (a deadlock: box 8 x 2 x 4, turn right,
            # reverse, turn left, asynchronous, drop 0.3, seed 4).
            ctx.cancel(m.up, o.INIT_LCHILD)
            ctx.cancel(m.side, o.INIT_LCHILD)
            ctx.ask(OPPOSITE[m.fwd], o.JUNCTION, (J_COMMIT, count, turn))
        else:
            call_off(m, ctx, body[0] == 1)
    elif kind == o.JUNCTION and phase == T_COMMIT:
        if body[0] != 1:
            call_off(m, ctx, False)
            return
        nfwd = turned(m.fwd, m.up, turn)
        frame = (count, turn, m.rev, nfwd, m.fwd)
        ctx.become(Headless(m.fwd, m.side, m.up, m.rev, count))
        if nfwd == m.side:  # left: the PUSHER's child pushes the corner's modules out
            ctx.ask(m.up, o.JUNCTION, (J_PUSHER, *frame))
        ctx.ask(m.side, o.JUNCTION, (J_SHARED, *frame))
        ctx.to_controller(o.ACK_CHANGE_DIRECTION, (count,))


# -- R0, the L-main behind the deciding one ----------------------------------------------------
def headless_question(m: LMain, ctx, face: int, kind: int, body: tuple):
    """BECOME-HEADLESS and the JUNCTION questions to ``R0`` (from the true-frontend ahead), and
    J_LEVEL to the L-main above a deciding ``Y`` (from below)."""
    if kind == o.JUNCTION and body and body[0] == J_LEVEL and face == OPPOSITE[m.up]:
        return level_question(m, ctx, body)
    if kind == o.JUNCTION and body and body[0] == J_LPREP and face == OPPOSITE[m.up]:
        return level_prep(m, ctx, body)
    if kind == o.JUNCTION and body and (body[0] == J_SIDE or body[0] == J_PROBE):
        return side_question(m, ctx, face, body)
    if kind == o.JUNCTION and body and body[0] == J_GPREP:
        return grid_prep(m, ctx, face, body)
    if kind == o.JUNCTION and body and body[0] == J_GONE:
        return gone_question(m, ctx, face, body)
    if face != m.fwd:
        return None
    if kind == o.BECOME_HEADLESS:
        if m.status != o.MIDDLE or m.phase not in (0, J_HOLD) or body[-1] != m.rev:
            return (0,)
        if m.phase == 0:
            return (0,)  # not held (it was not the true-frontend asked to stop being it)
        return (1,) if m.complete else None
    tag = body[0]
    if tag == J_RELEASE:
        if m.status == o.MIDDLE and m.phase == J_HOLD:
            m.phase = 0
            m._set_status(ctx, o.MIDDLE)
        return ()
    if tag == J_COMMIT:
        if m.status != o.MIDDLE or m.phase != J_HOLD or not m.complete:
            return (0,)
        _, count, turn = body
        nfwd = turned(m.fwd, m.up, turn)
        if nfwd == m.side:
            ctx.become(JunctionG(m, nfwd, count, turn))
        else:
            ctx.become(RightG(m, nfwd, count, turn))
        return (1,)
    return None


class JunctionG(LMain):
    """``R0``: the old frame's L-main of the slice ``G`` until the old section is gone behind it,
    then the new row 0's L-main (a backend) in the new frame."""

    __slots__ = ("nfwd", "nside", "tdir")
    name = "lmain"

    def __init__(self, m: LMain, nfwd: int, count: int, turn: int) -> None:
        LMain.__init__(self, m.fwd, m.side, m.up, o.MIDDLE, m.flags | o.JUNCTION_G, True, m.rev)
        if m.flags & (o.HAS_LEFT | o.HAS_RIGHT):
            self.flags |= _SIDE_WAIT  # an outer tunnel (a tunnel inside it still beside it)
        if side_k(m) >= 0:
            self.flags |= _SIDE_INNER  # an inner one (a middle one of three or more: both)
        self.turn = count
        self.nfwd = nfwd
        self.nside = m.fwd
        self.tdir = turn

    def on_start(self, ctx) -> None:
        frame = (self.turn, self.tdir, self.rev, self.nfwd, self.nside)
        nb = self.flags & o.HAS_ABOVE | new_side(self.flags)  # (below: the PULLER senses)
        ctx.ask(self.side, o.JUNCTION, (J_ROW1, *frame, nb) if nb else (J_ROW1, *frame))
        ctx.stay_awake()

    def _backend(self, ctx, complete: bool, dirty: bool) -> None:
        if self.flags & o.JUNCTION_G and self.phase == B_CLEAR:  # the old section is gone
            if self.flags & _SIDE_WAIT and not self.flags & _GONE:
                return  # the outer of two side by side: the inner one's old section is behind
            inner = self.flags & _SIDE_INNER
            side = o.HAS_RIGHT if self.flags & _SIDE_WAIT else 0  # the inner tunnel, beside
            self.flags = o.initial_flags(self.flags & VERTICAL | side)
            if inner:
                self.flags |= _LEFT_LATER
            self.fwd, self.side = self.nfwd, self.nside
            self.status = o.BACKEND
            self.phase = B_WAIT
            self.dirty = True
            self._init_children(ctx)
            if inner:
                gone(self, ctx, 2)  # to the outer tunnel's junction row, 2 rows on: J_GONE
            ctx.watch(self.watched())
            ctx.stay_awake()
            return
        LMain._backend(self, ctx, complete, dirty)

    def _reverse(self, ctx, count: int, came_from: int) -> None:
        later = self.flags & _LEFT_LATER
        LMain._reverse(self, ctx, count, came_from)
        beside_after_reversal(self, later)


class Headless(Role):
    """``Y`` after the decision: the PUSHER's L-main, the new row 0's L-child-2 once ``R0``
    takes the new frame (its INIT-LCHILD comes from ``R0``, along the old ``-fwd``)."""

    __slots__ = ("fwd", "side", "up", "rev", "turn")
    name = "lmain"  # the PUSHER L-main (paper, 7.3); an L-main no longer of the tunnel's line

    def __init__(self, fwd: int, side: int, up: int, rev: int, turn: int) -> None:
        self.fwd, self.side, self.up, self.rev, self.turn = fwd, side, up, rev, turn

    def on_tell(self, ctx, face, kind, body):
        if kind == o.CHANGE_DIRECTION and face == o.CONTROLLER_FACE and body[0] <= self.turn:
            ctx.to_controller(o.ACK_CHANGE_DIRECTION, (body[0],))

    def on_question(self, ctx, face, kind, body):
        if kind == o.INIT_LCHILD and face == OPPOSITE[self.fwd] and body[2] != self.fwd:
            if ctx.asking(self.up, o.JUNCTION) or ctx.asking(self.side, o.JUNCTION):
                return None  # its L-children not yet told their junction roles (a new role
                # would drop those questions)
            from .lchild import make_lchild

            ctx.become(make_lchild(body))
            return ()
        if kind == o.DIS_READY:
            return (body[0],)
        if kind == o.JUNCTION and body and body[0] == J_PROBE:
            return (1,)  # the outer tunnel's Y: an L-group of it stood at this slice
        if kind == o.JUNCTION and body and body[0] == J_GONE:
            return gone_relay(ctx, face, body)
        if kind == o.ASM_READY:
            # From the inner tunnel's new row beside it: this junction row is complete (its
            # eight cells are all there), whatever frame its L-main is in yet.
            return (body[0],)
        return None


# -- the PULLER (R0's L-child-2) and its temporary child --------------------------------------
def child_question(c, ctx, face: int, body: tuple):
    """JUNCTION questions to an L-child (of ``Y`` or of ``R0``)."""
    tag = body[0]
    if tag == J_AHEAD:
        return (1,)
    if (tag == J_SIDE or tag == J_PROBE or tag == J_GPREP) and c.child == o.LCHILD2:
        return side_relay(c, ctx, face, body)
    if tag == J_GONE:
        return gone_relay(ctx, face, body)
    if tag == J_LEVEL or tag == J_LPREP:
        return level_relay(c, ctx, face, body)
    if tag == J_BELOW:
        return (1, c.status) if c.child == o.LCHILD1 and face == c.outward() else None
    if tag == J_FREE and c.child == o.LCHILD1:
        ctx.become(Free(rev=c.rev))
        return ()
    if len(body) < 6:
        return None
    _, count, turn, rev, nfwd, nside = body[:6]
    nb = body[6] if len(body) > 6 else 0  # the new row 1's tunnels above and beside
    if (tag == J_SHARED and c.fwd == nfwd) or (tag == J_DUAL and isinstance(c, DualChild)):
        return ()  # told again (the reply was lost): it has its junction role already
    if tag == J_ROW1 and c.child == o.LCHILD2 and face == c.to_main():
        status = o.TRUE_FRONT if nfwd == c.side else o.MIDDLE  # left: the front; right: behind it
        ctx.become(Puller(c.fwd, c.side, c.up, rev, count, nfwd, nside, status, nb))
        return ()
    if tag == J_DUAL and c.child == o.LCHILD1 and face == c.to_main():
        # (Its own frame may be the new one already: R0's INIT-LCHILD can come first.)
        ctx.become(DualChild(o.TRUE_FRONT, nfwd, nside, c.up, rev, nside, OPPOSITE[nfwd]))
        return ()
    if tag == J_PUSHER and c.child == o.LCHILD1 and face == c.to_main():
        ctx.become(Pusher(nfwd, nside, c.up, rev, count))
        return ()
    if tag == J_SHARED and c.child == o.LCHILD2 and face == c.to_main():
        ctx.become(LChild2(o.TRUE_FRONT, nfwd, nside, c.up, rev))
        return ()
    return None


# -- stacked tunnels: the bottom decides the slice, the level above follows -------------------
def ask_level(m: LMain, ctx) -> bool:
    """The bottom's alt-frontend ``Y`` with a turn pending and a tunnel above: ask it (through
    ``Y``'s L-child-1) to turn at the same slice.  An alt-frontend above expecting the turn: wait
    for the bottom's word, or until the L-group below it has passed.  True while waiting."""
    if m.phase == T_AGREED:
        return tell_inner_above(m, ctx)  # two by two: the outer upper level tells the inner one
    if m.phase == T_PASS:
        return False
    if square_decider(m):
        return decide_square(m, ctx)  # two by two: ask everyone first, then commit
    side = ask_side(m, ctx)  # side-by-side tunnels: the outer one tells the inner one
    if side is not None:
        return side
    if m.flags & o.HAS_ABOVE and not m.flags & o.HAS_BELOW:
        if not ctx.asking(m.up, o.JUNCTION):
            ctx.ask(m.up, o.JUNCTION, (J_LEVEL, *m.pending, m.rev))
        return True
    if m.flags & o.HAS_BELOW:  # (a middle level too: it is told, and tells the one above)
        # A level above expecting the turn: it does not take the front from the L-group behind
        # before the bottom has told it to turn here, or has itself passed this slice.
        down = OPPOSITE[m.up]
        if not ctx.asking(down, o.JUNCTION):
            ctx.ask(down, o.JUNCTION, (J_BELOW,))
        ctx.stay_awake()
        return True
    return False


def level_relay(c, ctx, face: int, body: tuple):
    """``Y``'s L-child-1: pass J_LEVEL on to the L-main above, and give its answer."""
    if face != c.to_main() or c.child != o.LCHILD1:
        return None
    shift = _LEVEL_SHIFT if body[0] == J_LEVEL else _LPREP_SHIFT
    state = c.relaying >> shift & 3
    if state >= 2:
        return (1 if state == 2 else 0,)
    out = c.outward()
    if not ctx.touching(out):
        return None  # nobody above yet: the level above has not reached this slice
    if not ctx.asking(out, o.JUNCTION):
        ctx.ask(out, o.JUNCTION, body)
    c.relaying |= 1 << shift
    return None


def level_reply(c, ctx, face: int, body: tuple) -> None:
    """The answer from above to a relayed J_LEVEL (and, to an L-child-2, to a relayed J_SIDE or
    J_PROBE)."""
    if c.child == o.LCHILD2:
        side_relay_reply(c, ctx, face, body)
        return
    # (The two by two decider's J_LPREP is answered before its J_LEVEL is asked.)
    shift = _LPREP_SHIFT if c.relaying >> _LPREP_SHIFT & 3 == 1 else _LEVEL_SHIFT
    if face == c.outward() and c.relaying >> shift & 3 == 1 and len(body) == 3:
        c.relaying &= ~(3 << shift)  # a free module in the L-main's place: not yet, again
    elif face == c.outward() and c.relaying >> shift & 3 == 1 and body:
        c.relaying = c.relaying & ~(3 << shift) | (2 if body[0] == 1 else 3) << shift


def level_question(m: LMain, ctx, body: tuple):
    """The L-main above ``Y`` (its column's next level at the same slice): turn here too, if it
    is an alt-frontend that has not yet asked to take the front (then nothing has been pushed
    out of its path space and the L-group behind it can still hold); else it has passed."""
    _, count, turn, rev = body
    if m.status == o.ALT_FRONT and m.phase == T_AGREED:
        return (1,)
    if rev != m.rev:
        return (0,)
    if (
        m.status == o.ALT_FRONT
        and m.phase == 0
        and (m.pending is None or m.pending == (count, turn))
        and count == m.turn + 1
        and not ctx.asking(OPPOSITE[m.fwd], o.STOP_BEING_FRONTEND)
    ):
        m.pending = (count, turn)
        if m.flags & o.HAS_ABOVE:
            # A middle level of three or more stacked: the level above first (J_LEVEL, which
            # commits it on yes).  This one holds meanwhile (the word below), so it agrees once
            # that one has: the levels commit from the top down, the decider last.
            state = _side_state(m, _SQ)
            if state == 0 or (state == 1 and not ctx.asking(m.up, o.JUNCTION)):
                ctx.ask(m.up, o.JUNCTION, (J_LEVEL, count, turn, rev))
                _set_bits(m, _SQ, 1)
                ctx.stay_awake()
                return None
            if state != 2:
                return None if state == 1 else (0,)
        m.phase = T_AGREED
        ctx.stay_awake()
        return (1,)
    return (0,)


class Puller(LMain):
    """The new row 1's L-main (a true-frontend in the new frame) that is also, in the old frame,
    ``G``'s L-child-2: it answers ``G``'s INIT-LCHILD and READY-TO-DIS, and directs the modules
    behind it (old frame) once ``G`` is a backend.  Its L-child-1 place holds the temporary
    child; whoever a pull puts there is made the temporary child again."""

    __slots__ = ("ofwd", "oside", "gstat")
    name = "lmain"

    def __init__(
        self,
        ofwd: int,
        oside: int,
        up: int,
        rev: int,
        count: int,
        nfwd: int,
        nside: int,
        status: int = o.TRUE_FRONT,
        nb: int = 0,
    ) -> None:
        LMain.__init__(self, nfwd, nside, up, status, o.initial_flags(nb), False, rev)
        # The outer tunnel's: the inner one's old section behind; the inner one's of a right
        # turn: nobody to its left (yet).
        self.flags |= nb & _SIDE_WAIT | (_LEFT_LATER if nb & _LEFT_LATER_WIRE else 0)
        if nb & o.HAS_LEFT:
            # The inner tunnel's: beside it is its own old section, no column to wait for; the
            # rows its front makes have the outer tunnel's beside them (INIT-LMAIN).
            self.flags |= o.ASM_LEFT | o.LEFT_TOLD  # (told: the outer tunnel's J_SIDE)
        self.turn = count
        self.ofwd = ofwd
        self.oside = oside
        self.gstat = o.MIDDLE

    def _old_order(self) -> tuple:
        # Old frame, behind L-child-2: go behind the L-main.
        return o.order(o.GOTO, self.ofwd, self.oside, self.up, OPPOSITE[self.oside], self.rev)

    def _g_back(self) -> bool:
        return self.gstat == o.BACKEND or self.gstat == o.BACKEND_CLEAR

    def _init_children(self, ctx, present_only: bool = False) -> None:
        LMain._init_children(self, ctx, present_only)
        if self.gstat == _RETIRED:
            return  # (its L-child-1 place holds an ordinary L-child-1 from now on)
        body = (o.LCHILD_TEMP, self.status, self.fwd, self.side, self.up, self.rev)
        ctx.ask(self.up, o.INIT_LCHILD, (*body, OPPOSITE[self.ofwd]))

    def _reverse(self, ctx, count: int, came_from: int) -> None:
        """A reversal comes only once the junction is gone (:func:`holds_reverse`): from now on
        an ordinary L-main of the new section.  Its temporary child would go on pulling in
        whoever comes behind it along the old forward (beside another tunnel, once reversed,
        that tunnel's modules), and it on making whoever comes into that place a temporary
        child: INIT-LCHILD makes it an ordinary L-child-1."""
        self.gstat = _RETIRED
        later = self.flags & _LEFT_LATER
        LMain._reverse(self, ctx, count, came_from)
        beside_after_reversal(self, later)

    def watched(self) -> int:
        if self.gstat == _RETIRED:
            return LMain.watched(self)
        mask = LMain.watched(self) | 1 << self.up
        if self._g_back():
            mask |= 1 << OPPOSITE[self.ofwd]
        return mask

    def on_question(self, ctx, face, kind, body):
        if self.gstat == _RETIRED:
            return LMain.on_question(self, ctx, face, kind, body)
        if face == OPPOSITE[self.oside] and kind == o.INIT_LCHILD and len(body) == 6:
            self.gstat = body[1]
            self.dirty = True
            ctx.stay_awake()
            return ()
        if face == OPPOSITE[self.oside] and kind == o.READY_TO_DIS and self.gstat >= 0:
            return (0 if ctx.touching(OPPOSITE[self.ofwd]) else 1,)
        if kind == o.JUNCTION and body[0] == J_ROW1:
            return ()  # told again (the reply was lost): it is the PULLER already
        if face == OPPOSITE[self.oside] and kind == o.JUNCTION and body[0] == J_GSTAT:
            self.gstat = body[1]
            self.dirty = True
            ctx.stay_awake()
            return ()
        if face == OPPOSITE[self.oside] and kind == o.JUNCTION and body[0] == J_END:
            # Right turn: the old section is gone; this row, the last, is the backend now (the
            # outer one of two tunnels side by side: once the inner one's old section behind
            # it is gone too: J_GONE).
            if self.gstat >= 0:
                self.gstat = -2 if self.flags & _SIDE_WAIT else -1
                if self.gstat == -1:
                    self._set_status(ctx, o.BACKEND)
                ctx.stay_awake()
            return ()
        if face == OPPOSITE[self.ofwd] and kind == o.BECOME_FREE:
            return self._old_order() if self._g_back() else None
        return LMain.on_question(self, ctx, face, kind, body)

    def on_tick(self, ctx):
        if self.gstat == _RETIRED:
            LMain.on_tick(self, ctx)
            return
        if self.gstat == -2 and self.flags & _GONE:
            self.gstat = -1
            self._set_status(ctx, o.BACKEND)
        dirty = self.dirty
        up = self.up
        if ctx.contact_changed(up) and ctx.touching(up):
            # A pull put another module in the temporary child's place.
            self.acks &= ~V_ACK
            body = (o.LCHILD_TEMP, self.status, self.fwd, self.side, up, self.rev)
            ctx.ask(up, o.INIT_LCHILD, (*body, OPPOSITE[self.ofwd]))
        LMain.on_tick(self, ctx)
        if dirty:
            ctx.watch(self.watched())
        behind = OPPOSITE[self.ofwd]
        direct(ctx, behind, self._old_order() if self._g_back() else None, dirty)


class RightG(LMain):
    """Right turn: ``R0`` is the new row 0's L-main, the true-frontend of the new section (new
    frame), and at once, until the old section is gone, the old frame's L-main of ``G``: it
    takes the backend status from the old section's last L-group, directs the modules behind it
    and checks, in the old frame, the spaces behind ``G`` (its L-child-2, the PULLER; itself; its
    L-child-1, through the temporary child); once clear, the PULLER's row is the backend."""

    __slots__ = ("ofwd", "oside", "gstat", "gphase")
    name = "lmain"

    def __init__(self, m: LMain, nfwd: int, count: int, turn: int) -> None:
        nb = m.flags & VERTICAL
        LMain.__init__(self, nfwd, m.fwd, m.up, o.TRUE_FRONT, o.initial_flags(nb), False, m.rev)
        if m.flags & (o.HAS_LEFT | o.HAS_RIGHT):
            # The outer of two tunnels side by side: the inner one beside it in the new frame.
            self.flags = o.initial_flags(nb | o.HAS_RIGHT) | _SIDE_WAIT
        if side_k(m) >= 0:
            # The inner one: the rows its front makes have the outer one's beside them (a
            # middle one of three or more side by side: both).
            self.flags |= _SIDE_INNER | o.HAS_LEFT | o.ASM_LEFT | o.LEFT_TOLD  # (told: J_SIDE)
        self.turn = count
        self.ofwd, self.oside = m.fwd, m.side
        self.gstat = o.MIDDLE
        self.gphase = 0

    def on_start(self, ctx) -> None:
        frame = (self.turn, 0, self.rev, self.fwd, self.side)
        nb = self.flags & (o.HAS_ABOVE | _SIDE_WAIT)  # (below: the PULLER senses)
        if self.flags & _SIDE_WAIT:
            nb |= o.HAS_RIGHT  # the PULLER's row: the inner tunnel's beside it
        if self.flags & _SIDE_INNER:
            nb |= _LEFT_LATER_WIRE  # the inner one's PULLER row: nobody to its left until reversed
        ctx.ask(self.up, o.JUNCTION, (J_DUAL, *frame))
        ctx.ask(self.oside, o.JUNCTION, (J_ROW1, *frame, nb) if nb else (J_ROW1, *frame))
        LMain.on_start(self, ctx)

    def _g_back(self) -> bool:
        return self.gstat == o.BACKEND

    def watched(self) -> int:
        mask = LMain.watched(self)
        if self._g_back():
            mask |= 1 << OPPOSITE[self.ofwd]
        return mask

    def on_question(self, ctx, face, kind, body):
        if kind == o.BECOME_BACKEND and face == OPPOSITE[self.ofwd] and self.gstat >= 0:
            if body and body[-1] != self.rev:
                return None
            if self.gstat == o.MIDDLE:
                self.gstat = o.BACKEND
                self.gphase = G_CHECK2
                self.dirty = True
                for f in (self.up, self.oside):
                    ctx.ask(f, o.JUNCTION, (J_GSTAT, o.BACKEND))
                ctx.stay_awake()
            return ()
        return LMain.on_question(self, ctx, face, kind, body)

    def on_reply(self, ctx, face, kind, body):
        if kind == o.READY_TO_DIS and self.gphase:
            if self.gphase == G_CHECK2 and face == self.oside and body[0] == 1:
                self.gphase = G_SELF
            elif self.gphase == G_CHECK1 and face == self.up and body[0] == 1:
                self.gphase = G_CLEAR
            ctx.stay_awake()
            return
        if kind == o.JUNCTION and self.gstat >= 0:
            # (Its own junction's.  Once the old section is gone it is an ordinary L-main of
            # the new section, whose preps and decisions of a later turn are answered here
            # too: dropped, a prep across it waited for ever, the whole turn with it: box 8 x
            # 8 x 2, right, reversed, left, serial, seed 1.)
            return
        LMain.on_reply(self, ctx, face, kind, body)

    def on_tick(self, ctx):
        dirty = self.dirty
        LMain.on_tick(self, ctx)
        if self.gstat < 0:
            return
        behind = OPPOSITE[self.ofwd]
        old = o.order(o.GOTO, self.ofwd, self.oside, self.up, self.up, self.rev)
        direct(ctx, behind, old if self._g_back() else None, dirty)
        if dirty:
            ctx.watch(self.watched())
        phase = self.gphase
        if phase == G_CHECK2 and not ctx.asking(self.oside, o.READY_TO_DIS):
            ctx.ask(self.oside, o.READY_TO_DIS, (0,))
        if phase == G_SELF and not ctx.touching(behind):
            self.gphase = phase = G_CHECK1
        if phase == G_CHECK1 and not ctx.asking(self.up, o.READY_TO_DIS):
            ctx.ask(self.up, o.READY_TO_DIS, (0,))
        if phase == G_CLEAR:
            # The old section is gone: G is no more; the PULLER's row is the backend.
            self.gstat = -1
            self.gphase = 0
            ctx.cancel(behind, o.MOVE_DIRECTION)
            ctx.ask(self.oside, o.JUNCTION, (J_END,))
            ctx.ask(self.up, o.JUNCTION, (J_END,))
            if self.flags & _SIDE_INNER:
                gone(self, ctx, 1)  # to the outer tunnel's junction row, 1 row on: J_GONE
            ctx.watch(self.watched())
        ctx.stay_awake()


class DualChild(LChild1):
    """Right turn: ``R0``'s L-child-1, the new row 0's L-child-1 (new frame) and, until the old
    section is gone, ``G``'s L-child-1 in the old frame: it directs the modules behind it, gives
    them their way in, and answers ``G``'s READY-TO-DIS (behind it, then behind ``G``'s path
    space, through the temporary child there, which must be in its place)."""

    __slots__ = ("ofwd", "oside", "gstat", "gclear")
    name = "lchild1"

    def __init__(
        self, status: int, fwd: int, side: int, up: int, rev: int, ofwd: int, oside: int
    ) -> None:
        LChild1.__init__(self, status, fwd, side, up, rev)
        self.ofwd, self.oside = ofwd, oside
        self.gstat = o.MIDDLE
        self.gclear = -1

    def on_start(self, ctx) -> None:
        # The new row 0's path module is still Y's L-child-1: make it a free module first.
        ctx.ask(self.side, o.JUNCTION, (J_FREE,))
        LChild1.on_start(self, ctx)

    def _old_order(self) -> tuple:
        return o.order(o.GOTO_ENTER, self.ofwd, self.oside, self.up, self.oside, self.rev)

    def _g_back(self) -> bool:
        return self.gstat == o.BACKEND

    def watched(self) -> int:
        mask = LChild1.watched(self)
        if self._g_back():
            mask |= 1 << OPPOSITE[self.ofwd]
        return mask

    def on_question(self, ctx, face, kind, body):
        if kind == o.JUNCTION and face == self.to_main() and body[0] == J_GSTAT:
            self.gstat = body[1]
            self.dirty = True
            ctx.stay_awake()
            return ()
        if kind == o.JUNCTION and face == self.to_main() and body[0] == J_END:
            self.gstat = -1
            ctx.cancel(OPPOSITE[self.ofwd], o.MOVE_DIRECTION)
            self.dirty = True
            ctx.stay_awake()
            return ()
        if kind == o.BECOME_FREE and face == OPPOSITE[self.ofwd] and self.gstat >= 0:
            return self._old_order() if self._g_back() else None
        if kind == o.READY_TO_DIS and face == self.to_main() and self.gstat >= 0:
            behind, path = OPPOSITE[self.ofwd], self.oside
            if ctx.touching(behind):
                self.gclear = -1
                return (0,)
            if not ctx.touching(path):
                return None  # the temporary child is on its way into its place
            if self.gclear < 0:
                if not ctx.asking(path, o.BACK_CLEAR):
                    ctx.ask(path, o.BACK_CLEAR, (self.ofwd,))
                return None
            answer, self.gclear = self.gclear, -1
            return (answer,)
        return LChild1.on_question(self, ctx, face, kind, body)

    def on_reply(self, ctx, face, kind, body):
        if kind == o.BACK_CLEAR and face == self.oside and self.gstat >= 0:
            self.gclear = body[0]
            return
        if kind == o.JUNCTION and face == self.side:
            self.dirty = True  # the path module is a free module now: its order again
            ctx.stay_awake()
            return
        LChild1.on_reply(self, ctx, face, kind, body)

    def on_tick(self, ctx):
        dirty = self.dirty
        LChild1.on_tick(self, ctx)
        if self.gstat >= 0:
            behind = OPPOSITE[self.ofwd]
            direct(ctx, behind, self._old_order() if self._g_back() else None, dirty)
            if dirty:
                ctx.watch(self.watched(), 0)


class TempChild(LChild1):
    """The PULLER's temporary L-child: the new row 1's L-child-1 (it gives the corner's
    orders), and the old frame's path module of ``G``: a module arriving behind it (``back``)
    is pulled in once the corner is empty; the pull takes it into the corner, where it is a
    free module with the path order, and the module pulled takes its place."""

    __slots__ = ("back", "moving", "ahead")
    name = "lchild1"  # a (temporary) L-child-1
    child = o.LCHILD_TEMP

    def __init__(self, status: int, fwd: int, side: int, up: int, rev: int, back: int) -> None:
        LChild1.__init__(self, status, fwd, side, up, rev)
        self.back = back
        self.moving = False
        self.ahead = -1  # the module ahead: held by an L-group (1), free (0), not asked (-1)

    def _free_ahead(self, ctx) -> bool:
        """Might the module ahead hang on this one alone (a free module on its way to the new
        front's L-main place)?  Then this one stays until it has gone on or been made an
        L-group module (supported by its L-main)."""
        fwd = self.fwd
        if not ctx.touching(fwd):
            self.ahead = -1
            return False
        if ctx.contact_changed(fwd):
            self.ahead = -1
        if self.ahead != 1:
            if not ctx.asking(fwd, o.JUNCTION):
                ctx.ask(fwd, o.JUNCTION, (J_AHEAD,))
            ctx.stay_awake()
            return True
        return False

    def on_question(self, ctx, face, kind, body):
        if kind == o.INIT_LCHILD and face == self.to_main() and body[0] == o.LCHILD1:
            # Its PULLER has reversed (the junction is long gone): an ordinary L-child-1.
            if self.moving:
                return None  # on its way into the corner: asked again there, by whoever
            from .lchild import make_lchild

            ctx.become(make_lchild(body))
            return ()
        if kind == o.INIT_LCHILD and face == self.to_main():
            status, fwd, side, up, rev = body[1:6]
            if len(body) > 6:
                self.back = body[6]
            if status != self.status or fwd != self.fwd or rev != self.rev:
                self.status, self.fwd, self.side, self.up, self.rev = status, fwd, side, up, rev
                self.dirty = True
                self.path_orders(ctx, True)
                ctx.stay_awake()
            return self.acknowledge(ctx)
        if kind == o.BACK_CLEAR:
            return (0 if ctx.touching(OPPOSITE[body[0]]) else 1,)
        if kind == o.PUSH_REQUEST and face == self.side:
            # The corner's module asks to be pushed along the old forward: an old order (the
            # true-frontend's, repeated after this one's) reached it last.  The corner's again.
            self.dirty = True
            ctx.stay_awake()
            return None
        return LChild1.on_question(self, ctx, face, kind, body)

    def on_tick(self, ctx):
        if self.moving:
            # On its way into the corner (a move may be slow): it directs nobody, least of all
            # the module beyond the corner, which beside another tunnel is one of that one's.
            return
        back, path = self.back, self.side
        ahead = self._free_ahead(ctx)
        if not self.moving and ctx.touching(back) and not ctx.touching(path) and not ahead:
            # Into the corner: may the module behind be pulled along?
            if not ctx.asking(back, o.JUNCTION):
                ctx.ask(back, o.JUNCTION, (J_PULL, OPPOSITE[back]))
        LChild1.on_tick(self, ctx)
        ctx.watch(self.watched() | 1 << back, 1 << path)

    def on_reply(self, ctx, face, kind, body):
        if kind == o.JUNCTION and face == self.fwd:
            self.ahead = body[0] if body else 0
            ctx.stay_awake()
            return
        if kind != o.JUNCTION or face != self.back:
            LChild1.on_reply(self, ctx, face, kind, body)
            return
        path = self.side
        if self.moving or ctx.requested or ctx.touching(path) or not ctx.touching(face):
            ctx.stay_awake()
            return
        if ctx.touching(self.fwd) and self.ahead != 1:
            ctx.stay_awake()
            return
        # A module of the old section's flow (FORWARD): pull it in, it takes this place.  The
        # path module of the old section's backend (WAIT-PULL): slide on alone, it comes in by
        # itself pulling its follower.  Any other (the backend's modules once it is clear): pull
        # it only if nobody is behind it (it would be cut off), else slide on alone.
        order = body[1] if len(body) > 2 else o.NONE
        if order == o.NONE:
            ctx.stay_awake()  # no order yet: ask again
            return
        if order == o.FORWARD:
            how = PULL
        elif order == o.WAIT_PULL:
            how = SLIDE
        else:
            how = PULL if body[2] == 1 else SLIDE
        if ctx.why_not(path, how) is None:
            ctx.move(path, how)
            self.moving = how  # (true)
        ctx.stay_awake()

    def on_moved(self, ctx, how):
        alone = self.moving == SLIDE
        self.moving = False
        if how == MOVED:
            # In the corner now: a free module with the corner's order.  Having slid in alone,
            # it leaves the place it left to the module that comes in by itself (were it to go
            # back, made the temporary child again, it could do so forever): not before its
            # next order (from the next temporary child) does it fill that L-child place.
            code = path_code(self.status)
            face = o.NOT_INTO + OPPOSITE[self.side] if alone and code == o.FORWARD else 0
            free = Free(code, self.fwd, self.side, self.up, face, self.rev)
            ctx.become(free)
            ctx.watch(free.watched())
        elif how == PUSHED or how == PULLED:
            LChild1.on_moved(self, ctx, how)
        else:
            ctx.stay_awake()


class Pusher(Role):
    """The PUSHER's temporary child: pushes the corner's module out along ``fwd`` when it asks
    (PUSH-ME) and slides back; takes the new row 0's path orders once they come."""

    __slots__ = ("fwd", "side", "up", "rev", "turn", "away", "moving")
    name = "lchild1"  # the PUSHER's temporary L-child (at L-child-1's place)

    def __init__(self, fwd: int, side: int, up: int, rev: int, turn: int) -> None:
        self.fwd, self.side, self.up, self.rev, self.turn = fwd, side, up, rev, turn
        self.away = False
        self.moving = False

    def on_start(self, ctx) -> None:
        ctx.stay_awake()

    def on_question(self, ctx, face, kind, body):
        if kind == o.JUNCTION:
            return ()  # J_PUSHER again (the reply was lost): it is the PUSHER's child already
        if kind == o.PUSH_REQUEST:
            if self.away or self.moving or face != self.fwd or ctx.requested:
                return None
            if not ctx.can_move(face, PUSH):
                return None
            ctx.move(face, PUSH)
            self.moving = True
            return ()
        if kind == o.MOVE_DIRECTION:
            if self.moving:
                return None
            if self.away and body[0] != o.FORWARD:
                return None  # in the corner just after a push: back first
            # At home: the new row 0's path orders.  In the corner, FORWARD: the new row 1 is
            # a middle L-group (its front is built), nobody is pushed out any more: it flows on.
            # (After a reversal, along the other way.)
            along = body[1] == self.fwd or body[5] > self.rev and body[1] == OPPOSITE[self.fwd]
            if along and face == OPPOSITE[self.side]:
                free = Free(*body)
                ctx.become(free)
                ctx.watch(free.watched())
            return ()
        if kind == o.BACK_CLEAR:
            if self.away or self.moving:
                return None
            return (0 if ctx.touching(OPPOSITE[body[0]]) else 1,)
        if kind == o.DIS_READY:
            return (body[0],)
        return None

    def on_moved(self, ctx, how):
        self.moving = False
        if how == MOVED:
            self.away = not self.away
        elif how == PUSHED or how == PULLED:
            ctx.become(Free(rev=self.rev))
            return
        ctx.stay_awake()

    def on_tick(self, ctx):
        if self.away and not self.moving and not ctx.requested:
            # (Not before the module pushed out has gone on: it hangs on this one alone.)
            if ctx.touching(self.fwd):
                ctx.stay_awake()
                return
            back = OPPOSITE[self.fwd]
            why = ctx.why_not(back)
            if why is None:
                ctx.move(back)
                self.moving = True
            ctx.stay_awake()


# -- side-by-side tunnels: the outer one decides, the inner one turns 2 slices on -------------
J_SIDE = 15  # (J_SIDE, k, count, turn, rev): the outer tunnel's deciding ``Y``, to the inner
# tunnel's L-main at its slice (relayed by the L-child-2 between them), and on along the inner
# tunnel, L-main to L-main: the inner tunnel's ``Y`` is ``k`` slices ahead (2 from the outer
# ``Y``'s slice).  Answer (1,): it turns there; (0,): it has passed that slice.  ``k = 3``: to the
# L-main behind the one told 2, which only drops its outer neighbour.
J_PROBE = 16  # an inner alt-frontend with a turn pending, sideways: is an L-group of the outer
# tunnel at this slice? (relayed by its L-child-2, or answered by the outer one's L-child-2)

_SIDE_K = 11  # L-main flags, 2 bits: k + 1 of the J_SIDE word it was told (0: none)
_SIDE_ASK = 13  # L-main flags, 2 bits: its J_SIDE question (1 asked, 2 yes, 3 no)
_SIDE_OUT, _SIDE_IN = 34, 36  # L-child-2 ``relaying`` bits: a relay outward, inward (1 asked,
# 2 yes, 3 no)


def toward(m, turn: int) -> int:
    """The neighbour flag of the tunnel toward the new direction (``HAS_RIGHT``: at ``+side``)."""
    return o.HAS_RIGHT if turned(m.fwd, m.up, turn) == m.side else o.HAS_LEFT


def side_k(m) -> int:
    """The inner tunnel's countdown to its turning slice told to ``m`` (-1: none)."""
    return (m.flags >> _SIDE_K & 3) - 1


def side_on(m) -> int:
    """Flags for INIT-LMAIN from the true-frontend ``m``: the countdown, one slice on."""
    if m.pending is None:
        return 0
    k, t = side_k(m), tent_k(m)
    return (k << _SIDE_K if k >= 1 else 0) | (t << _TENT if t >= 1 and k < 0 else 0)


def _side_state(m, shift: int) -> int:
    return m.flags >> shift & 3


def _set_bits(m, shift: int, value: int) -> None:
    m.flags = m.flags & ~(3 << shift) | value << shift


def drop_outer(m, ctx, turn: int) -> None:
    """The inner tunnel's L-groups from the slice behind the outer ``Y`` on have no outer
    neighbour in the old frame any more (beside them: the outer junction, or nothing)."""
    bit = toward(m, turn)
    if m.flags & bit:
        m.flags &= ~(bit | o.LEFT_TOLD) if bit == o.HAS_LEFT else ~bit
        if bit == o.HAS_RIGHT:
            m.flags |= o.DIS_SIDE
            ctx.cancel(m.side, o.DIS_READY)
        else:
            m.flags |= o.ASM_LEFT
            ctx.cancel(OPPOSITE[m.side], o.ASM_READY)
        ctx.stay_awake()


def ask_side(m: LMain, ctx):
    """An alt-frontend with a turn pending, complete, on the ground, beside another tunnel.  The
    outer one (no tunnel toward the new direction) asks the inner one (J_SIDE) to turn 2 slices
    on; the inner one takes the front only once told (its ``Y``: ``T_AGREED``; before it:
    ``T_PASS``) or once the outer tunnel has an L-group at its slice (J_PROBE: it has not
    turned before this slice).  True while waiting, False when decided, None: go on."""
    k = side_k(m)
    if k >= 0:  # the inner tunnel, told its countdown (its outer neighbour dropped)
        if k == 0 and tell_inward(m, ctx):
            return True
        m.phase = T_AGREED if k == 0 else T_PASS
        return False
    if not m.flags & (o.HAS_LEFT | o.HAS_RIGHT) or m.flags & o.HAS_BELOW:
        return None
    count, turn = m.pending
    bit = toward(m, turn)
    if m.flags & bit:  # the inner tunnel
        face = m.side if bit == o.HAS_RIGHT else OPPOSITE[m.side]
        if not ctx.asking(face, o.JUNCTION):
            ctx.ask(face, o.JUNCTION, (J_PROBE,))
        ctx.stay_awake()
        return True
    state = _side_state(m, _SIDE_ASK)
    if state == 2:
        return None
    if state == 3:
        m.phase = T_PASS
        return False
    face = m.side if m.flags & o.HAS_RIGHT else OPPOSITE[m.side]
    if not ctx.asking(face, o.JUNCTION):
        ctx.ask(face, o.JUNCTION, (J_SIDE, 2, count, turn, m.rev))
        _set_bits(m, _SIDE_ASK, 1)
    ctx.stay_awake()
    return True


def tell_inward(m: LMain, ctx) -> bool:
    """A middle tunnel of three or more side by side, at any level, its ``Y`` (told countdown 0): it
    is the outer one for the tunnel inside it, and before it takes the front it tells that one
    to turn 2 slices on (J_SIDE), as the outer tunnel told it.  True while waiting for the
    answer (a new role would drop the question).  The answer is yes: the tunnel inside was asked
    first (:func:`prep_across`, when this one was told) and holds since (at the bottom it takes
    the front only where this one has an L-group at its slice, J_PROBE; above, its tentative
    count holds it one slice before its turning slice); a no (never seen) would leave this
    tunnel turning alone, and is taken like a yes."""
    if not m.flags & (o.HAS_LEFT | o.HAS_RIGHT):
        return False  # nobody inside it (its outer neighbour is dropped)
    return _tell_inner_side(m, ctx)


def side_reply(m: LMain, ctx, face: int, body: tuple) -> bool:
    """Replies to J_SIDE, J_PROBE, J_GONE and J_GPREP (True if it was one)."""
    if grid_reply(m, ctx, face, body):
        return True
    k = (m.flags >> _GONE_K & 3) - 1
    along = face == m.fwd or face == OPPOSITE[m.fwd]  # (a reversal may have come between)
    if k >= 0 and (along if k > 0 else face == OPPOSITE[m.side]) and len(body) in (0, 3):
        if len(body) == 3:  # a free module there, not yet the L-group to tell: again
            ctx.ask(face, o.JUNCTION, (J_GONE, max(k - 1, 0)))
        else:
            _set_bits(m, _GONE_K, 0)
        return True
    if face == OPPOSITE[m.fwd]:
        return not body  # the L-main behind told to drop its outer neighbour (k = 3)
    if len(body) != 1:
        return False  # a free module's answer (nobody of an L-group there yet): asked again
    if _side_state(m, _PREP) == 1 and face != OPPOSITE[m.up] and face != m.up:
        # Two by two: the answer to a J_SIDE prep passed on along the inner tunnel, or the outer
        # upper level's to the inner one beside it.
        _set_bits(m, _PREP, 2 if body[0] == 1 else 3)
        ctx.stay_awake()
        return True
    if face == m.fwd:  # a J_SIDE passed on along the inner tunnel
        if _side_state(m, _SIDE_ASK) == 1:
            _set_bits(m, _SIDE_ASK, 2 if body[0] == 1 else 3)
            ctx.stay_awake()
            return True
        return False
    if face != m.side and face != OPPOSITE[m.side]:
        return False
    if m.status == o.ALT_FRONT and m.phase == T_AGREED and _side_state(m, _SIDE_ASK) == 1:
        # Two by two: the outer upper level, agreed with its bottom, told the inner one.
        _set_bits(m, _SIDE_ASK, 2 if body[0] == 1 else 3)
        ctx.stay_awake()
        return True
    if m.status != o.ALT_FRONT or m.pending is None or m.phase != 0:
        return True
    bit = toward(m, m.pending[1])
    if m.flags & bit:  # the inner one's J_PROBE: yes, the outer tunnel is at this slice
        if body[0] == 1:
            m.phase = T_PASS
    elif _side_state(m, _SIDE_ASK) == 1:  # the outer one's J_SIDE
        _set_bits(m, _SIDE_ASK, 2 if body[0] == 1 else 3)
    ctx.stay_awake()
    return True


def side_question(m: LMain, ctx, face: int, body: tuple):
    """J_PROBE (from the inner tunnel, sideways: an L-group is here) and J_SIDE (the countdown,
    from the side at the outer ``Y``'s slice, then from behind) to an L-main."""
    if body[0] == J_PROBE:
        return (1,) if face == m.side or face == OPPOSITE[m.side] else None
    if len(body) == 6:
        return side_prep(m, ctx, body, face)
    if len(body) != 5:
        return None
    _, k, count, turn, rev = body
    if rev != m.rev or count != m.turn + 1:
        return (0,)
    if k == 3:
        drop_outer(m, ctx, turn)
        return ()
    if k == 2 and face != OPPOSITE[m.fwd]:
        across = prep_across(m, ctx, count, turn)  # three or more side by side: the next first
        if across is not True:
            return across
    status = m.status
    ahead = status == o.MIDDLE or (status == o.TRUE_FRONT and m.phase == 1)  # F_ASKED
    if status == o.TRUE_FRONT and ctx.asking(m.fwd, o.INIT_LMAIN):
        return None  # the L-main ahead is being made: told once it is
    if ahead and k >= 1:
        state = _side_state(m, _SIDE_ASK)
        if state == 0 or (state == 1 and not ctx.asking(m.fwd, o.JUNCTION)):
            ctx.ask(m.fwd, o.JUNCTION, (J_SIDE, k - 1, count, turn, rev))
            _set_bits(m, _SIDE_ASK, 1)
            return None
        if state == 1:
            return None
        if state == 3:
            return (0,)
        # (Told its countdown too: the one told 1 is the inner junction's R0 even when the
        # front is already beyond it, as after a turn, when the turn comes from behind.)
        _set_bits(m, _SIDE_K, k + 1)
    elif status == o.ALT_FRONT or (status == o.TRUE_FRONT and k >= 1):
        if k == 0 and (m.phase != 0 or ctx.asking(OPPOSITE[m.fwd], o.STOP_BEING_FRONTEND)):
            return (0,)  # it has asked to take the front without the turn: passed
        if m.pending is None:
            m.pending = (count, turn)
        _set_bits(m, _SIDE_K, k + 1)
    else:
        return (0,)
    drop_outer(m, ctx, turn)
    if k == 2:
        ctx.ask(OPPOSITE[m.fwd], o.JUNCTION, (J_SIDE, 3, count, turn, rev))
    ctx.stay_awake()
    return (1,)


def side_relay(c, ctx, face: int, body: tuple):
    """An L-child-2 between two tunnels: J_PROBE from its L-main goes outward (from outside:
    answered, an L-group is here); J_SIDE goes on across, either way."""
    to_main, out = c.to_main(), c.outward()
    if body[0] == J_PROBE and face != to_main:
        # (From the tunnel at its ``side``, the inner one of a right turn: yes once its own
        # L-group is no longer the front, so that the inner lanes do not lead by a slice each
        # while the outer one decides: eight side by side then had no slice with an L-group of
        # every lane for the prep, box 8 x 16 x 4.)
        return (0,) if c.status == o.ALT_FRONT else (1,)
    prep = len(body) == 6  # two by two: the prep of the inner upper level (its own bits)
    grid = body[0] == J_GPREP  # a grid's prep across (its own bits too)
    if face == to_main:
        shift, onward = _GP_OUT if grid else _PREP_OUT if prep else _SIDE_OUT, out
    elif face == out and (body[0] == J_SIDE or grid):
        shift, onward = _GP_IN if grid else _PREP_IN if prep else _SIDE_IN, to_main
    else:
        return None
    state = c.relaying >> shift & 3
    if state >= 2:
        return (1 if state == 2 else 0,)
    if grid and face == to_main and c.status != o.ALT_FRONT and c.status != o.TRUE_FRONT:
        # (Behind its tunnel's front: its L-main hands the prep across on ahead if the tunnel
        # outward has no L-group at this slice, as after a turn of seven or more side by side.)
        if not ctx.touching(onward) or c.relaying & _GP_NOBODY:
            c.relaying &= ~_GP_NOBODY
            return (NOBODY,)
    if not ctx.touching(onward):
        return None  # nobody there yet
    if state == 0 or not ctx.asking(onward, o.JUNCTION):
        ctx.ask(onward, o.JUNCTION, body)
        c.relaying = c.relaying & ~(3 << shift) | 1 << shift
    return None


def side_relay_reply(c, ctx, face: int, body: tuple) -> None:
    shift = _SIDE_OUT if face == c.outward() else _SIDE_IN if face == c.to_main() else -1
    if shift >= 0 and c.relaying >> (shift + _GP_OUT - _SIDE_OUT) & 3 == 1:
        shift += _GP_OUT - _SIDE_OUT  # the answer to a grid's prep relayed that way
    elif shift >= 0 and c.relaying >> (shift + _PREP_OUT - _SIDE_OUT) & 3 == 1:
        shift += _PREP_OUT - _SIDE_OUT  # the answer to a prep relayed that way
    if shift < 0 or c.relaying >> shift & 3 != 1:
        return
    if len(body) != 1:  # not (yet) an L-group there: ask again
        c.relaying &= ~(3 << shift)
        if shift == _GP_OUT:
            c.relaying |= _GP_NOBODY
        return
    c.relaying = c.relaying & ~(3 << shift) | (2 if body[0] == 1 else 3) << shift


J_GONE = 17  # (J_GONE, k): the inner tunnel's old section is gone (from its junction's G, along
# its new section, ``k`` more rows, then sideways to the outer tunnel's junction row, whose
# L-child-2 place passes it on to its L-main): that row may now take the backend status.  Before,
# the modules of the inner one's old section, behind it, would be taken for its own stragglers.
_SIDE_WAIT = 1 << 15  # L-main flags: the outer junction's (R0 or PULLER), waiting for J_GONE
_GONE = 1 << 16  # L-main flags: J_GONE came
_SIDE_INNER = 1 << 17  # L-main flags: the inner junction's G (tells J_GONE once clear)
_GONE_K = 18  # L-main flags, 2 bits: k + 1 of the J_GONE being passed on (0: none)
_LEFT_LATER = 1 << 57  # L-main flags: an inner junction's row with no tunnel to its left (its
# own old section was there); once reversed, the outer tunnel's new section comes beside it.
# (Above the others: at bit 20 it shared a bit with a J_SIDE prep's state, ``_PREP``.)
_LEFT_LATER_WIRE = 1 << 20  # the same in J_ROW1's neighbour int (32 bits on the wire)


def beside_after_reversal(m: LMain, later: int) -> None:
    """After its reversal, an inner junction's row that had no left neighbour has one: the
    outer tunnel, whose front now goes past it.  As a front it waits for that column (and the
    rows it makes have it too), as a back it tells it, as in a straight robot two tunnels
    wide; without it the inner tunnel's front (2 rows ahead once reversed: its section was 2
    rows longer at the back) went on alone."""
    if later:
        m.flags = m.flags & ~o.ASM_LEFT | o.HAS_LEFT


def new_side(flags: int) -> int:
    """The neighbour a junction's PULLER row has in the new frame: the outer tunnel's, the inner
    one to its right (``+x``, the new side); the inner one's, the outer one's rows to its left."""
    right = o.HAS_RIGHT if flags & _SIDE_WAIT else 0
    return right | (o.HAS_LEFT if flags & _SIDE_INNER else 0)  # (a middle tunnel: both)


def gone(m: LMain, ctx, k: int, face: int = -1) -> None:
    """Pass J_GONE on: ``k`` rows on still (forward, or on ``face``: the way it was going, which
    is backward once a reversal has come between), or (``k = 0``) sideways to the outer
    tunnel."""
    if k == 0:
        face = OPPOSITE[m.side]
    elif face < 0:
        face = m.fwd
    ctx.ask(face, o.JUNCTION, (J_GONE, max(k - 1, 0)))
    _set_bits(m, _GONE_K, k + 1)
    ctx.stay_awake()


def gone_question(m: LMain, ctx, face: int, body: tuple):
    """J_GONE to an L-main: from behind, pass it on; from the side, it is the outer junction's
    L-main it was meant for."""
    if m.flags & _SIDE_WAIT:
        # (Sideways, which for the outer junction's R0 still in the old frame is along its fwd.)
        m.flags |= _GONE
        ctx.stay_awake()
    elif face == OPPOSITE[m.fwd] or face == m.fwd:
        # (From ahead: this tunnel has reversed since the word set out; it goes on the same way.)
        gone(m, ctx, body[1], OPPOSITE[face])
    return ()


def gone_relay(ctx, face: int, body: tuple):
    """The outer junction row's L-child-2 place: J_GONE goes on, straight through, to its L-main."""
    ctx.ask(OPPOSITE[face], o.JUNCTION, body)
    return ()


# -- two by two tunnels (box a x 4 x 4): the bottom outer tunnel asks everyone, then commits ---
J_LPREP = 18  # (J_LPREP, count, turn, rev): the bottom outer tunnel's deciding ``Y``, through its
# L-child-1, to the L-main above: could you (and the inner tunnel beside you) turn here?  (1,):
# yes, and it holds (it has the turn pending and waits for the word below, J_BELOW); (0,): no.
# Nothing is committed by it: the J_LEVEL that follows commits.
_PREP = 20  # L-main flags, 2 bits: a J_SIDE prep asked (1), answered yes (2), no (3)
_PREP_KEY = 22  # L-main flags, 2 bits: k + 1 of that prep (a later decision's prep is another)
_TENT = 24  # L-main flags, 2 bits: k + 1 of the countdown a prep found (tentative: 1 holds)
_SQ = 26  # L-main flags, 2 bits: the decider's J_LPREP asked (1), answered yes (2), no (3)
_LPREP_SHIFT = 38  # L-child-1 ``relaying`` bits: a relayed J_LPREP (1 asked, 2 yes, 3 no)
_PREP_OUT, _PREP_IN = 40, 42  # L-child-2 ``relaying`` bits: a relayed J_SIDE prep, each way


def tent_k(m) -> int:
    """The tentative countdown a J_SIDE prep left with ``m`` (-1: none)."""
    return (m.flags >> _TENT & 3) - 1


def held(m) -> bool:
    """An inner upper alt-frontend one slice before the turning slice a prep found: it does not
    pass it on the word below (J_BELOW), only once told its countdown (J_SIDE), so that it can
    still turn at the next slice, and not before the outer tunnel has (:func:`side_prep`)."""
    return side_k(m) < 0 and (tent_k(m) == 1 or gtent_k(m) == 1)


def _outer(m) -> bool:
    """Beside another tunnel, and none toward the new direction (the outer one)."""
    return bool(m.flags & (o.HAS_LEFT | o.HAS_RIGHT)) and not m.flags & toward(m, m.pending[1])


def square_decider(m: LMain) -> bool:
    """The bottom outer tunnel of two by two, not yet told anything: it decides."""
    flags = m.flags
    return bool(flags & o.HAS_ABOVE and not flags & o.HAS_BELOW and side_k(m) < 0 and _outer(m))


def _inner_face(m) -> int:
    return m.side if m.flags & o.HAS_RIGHT else OPPOSITE[m.side]


def decide_square(m: LMain, ctx) -> bool:
    """The bottom outer alt-frontend ``Y`` of two by two, complete, with a turn pending.  Asked
    first, without committing anyone (J_LPREP): the level above, which asks the inner upper tunnel
    beside it in turn (a J_SIDE prep); a no: this slice is passed, nobody has been told anything.
    Then the inner bottom tunnel (J_SIDE, which commits it, or answers no having changed nothing:
    this slice is passed), and only on its yes the level above (J_LEVEL: it held, so it agrees),
    which then tells the inner one above (J_SIDE: it held too, so it agrees).  A no after a yes
    thus never leaves one tunnel committed and another not.  True while waiting."""
    count, turn = m.pending
    up = m.up
    state = _side_state(m, _SQ)
    if state == 0 or (state == 1 and not ctx.asking(up, o.JUNCTION)):
        ctx.ask(up, o.JUNCTION, (J_LPREP, count, turn, m.rev))
        _set_bits(m, _SQ, 1)
        ctx.stay_awake()
        return True
    if state == 1:
        return True
    if state == 3:
        m.phase = T_PASS
        return False
    side = ask_side(m, ctx)  # the inner bottom tunnel: committed, or nothing changed
    if side is not None:
        return side
    if not ctx.asking(up, o.JUNCTION):
        ctx.ask(up, o.JUNCTION, (J_LEVEL, count, turn, m.rev))
    ctx.stay_awake()
    return True


def square_committed(m: LMain) -> bool:
    """An outer ``Y`` of two by two that has told the inner tunnel beside it to turn (the bottom
    one, with the level above held; the upper one, agreed with its bottom): it turns whatever is
    ahead of it.  There, in the old frame, is the inner new section's first L-main place, which
    the inner tunnel, told, may fill first (serial, drop 0.3, seed 2, left, the request at step
    49: the outer bottom ``Y`` called its turn off, the three others turned)."""
    if not m.flags & (o.HAS_LEFT | o.HAS_RIGHT) or _side_state(m, _SIDE_ASK) != 2:
        return False
    if side_k(m) == 0:
        return True  # a middle tunnel of three or more, told, that told the one inside it
    return bool(m.flags & o.HAS_BELOW or m.flags & o.HAS_ABOVE and _side_state(m, _SQ) == 2)


def tell_inner_above(m: LMain, ctx) -> bool:
    """The outer upper level of two by two, agreed with its bottom: before it takes the front,
    it tells the inner tunnel beside it its countdown (J_SIDE), as the bottom did.  True while
    waiting for the answer (a new role would drop the question)."""
    if not m.flags & o.HAS_BELOW or m.pending is None or not _outer(m):
        return False
    return _tell_inner_side(m, ctx)


def _tell_inner_side(m: LMain, ctx) -> bool:
    """Tell the tunnel inside this one its countdown, 2 slices on (J_SIDE), once, asking again
    while the question is lost; True while waiting for the answer."""
    state = _side_state(m, _SIDE_ASK)
    if state >= 2:
        return False
    face = _inner_face(m)
    if state == 0 or not ctx.asking(face, o.JUNCTION):
        count, turn = m.pending
        ctx.ask(face, o.JUNCTION, (J_SIDE, 2, count, turn, m.rev))
        _set_bits(m, _SIDE_ASK, 1)
    ctx.stay_awake()
    return True


def level_prep(m: LMain, ctx, body: tuple):
    """J_LPREP to the L-main above the two by two decider: could this level turn at this slice
    (as for J_LEVEL), and could the inner tunnel beside it turn 2 slices on (a J_SIDE prep)?  A
    yes leaves it holding: the turn pending, it waits for the word below (J_BELOW) as any level
    above; nothing else changes."""
    _, count, turn, rev = body
    if not (
        rev == m.rev
        and m.status == o.ALT_FRONT
        and m.phase == 0
        and (m.pending is None or m.pending == (count, turn))
        and count == m.turn + 1
        and not ctx.asking(OPPOSITE[m.fwd], o.STOP_BEING_FRONTEND)
    ):
        return (0,)
    if m.pending is None:
        m.pending = (count, turn)
        ctx.stay_awake()
    up = 2  # (no level above: nothing to ask there)
    if m.flags & o.HAS_ABOVE:
        # Three or more levels: the level above too (it asks the tunnel beside it in turn), at
        # the same time as the lane inside this one, so that the prep takes about as many round
        # trips as the larger of the levels and the lanes, not their product.
        up = _side_state(m, _LUP)
        if up == 0 or (up == 1 and not ctx.asking(m.up, o.JUNCTION)):
            ctx.ask(m.up, o.JUNCTION, body)
            _set_bits(m, _LUP, 1)
            up = 1
    across = 2  # (no lane inside it)
    if _outer(m):
        across = _prep_state(m, 2)
        face = _inner_face(m)
        if across == 0 or (across == 1 and not ctx.asking(face, o.JUNCTION)):
            ctx.ask(face, o.JUNCTION, (J_SIDE, 2, count, turn, rev, 1))
            _set_prep(m, 2, 1)
            across = 1
    # The answer waits for both (a no while the other is still out would leave a question
    # asked by a level that has already answered).
    if up == 1 or across == 1:
        return None
    return (1,) if up == 2 and across == 2 else (0,)


def _prep_state(m, k: int) -> int:
    if (m.flags >> _PREP_KEY & 3) != k + 1:
        return 0  # the prep of another decision (or none)
    return _side_state(m, _PREP)


def _set_prep(m, k: int, state: int) -> None:
    _set_bits(m, _PREP_KEY, k + 1)
    _set_bits(m, _PREP, state)


def side_prep(m: LMain, ctx, body: tuple, face: int = -1):
    """A J_SIDE prep (J_SIDE with a sixth element), along the inner upper tunnel of two by two: the
    same way as J_SIDE (could it turn ``k`` slices on?), but it changes nothing but the turn
    pending and the tentative countdown (so that the alt-frontend a slice before the one found
    holds there: :func:`held`)."""
    _, k, count, turn, rev, _ = body
    if rev != m.rev or count != m.turn + 1 or k > 2:
        return (0,)
    if k == 2 and face != OPPOSITE[m.fwd]:
        across = prep_across(m, ctx, count, turn)  # three or more side by side: the next first
        if across is not True:
            return across
    status = m.status
    ahead = status == o.MIDDLE or (status == o.TRUE_FRONT and m.phase == 1)  # F_ASKED
    if status == o.TRUE_FRONT and ctx.asking(m.fwd, o.INIT_LMAIN):
        return None  # the L-main ahead is being made: asked once it is
    if ahead and k >= 1:
        state = _prep_state(m, k)
        if state == 0 or (state == 1 and not ctx.asking(m.fwd, o.JUNCTION)):
            ctx.ask(m.fwd, o.JUNCTION, (J_SIDE, k - 1, count, turn, rev, 1))
            _set_prep(m, k, 1)
            return None
        if state == 1:
            return None
        return (1 if state == 2 else 0,)
    # Yes only if its front is at most one slice past the outer ``Y``'s: were it at the turning
    # slice already, it would turn (once told) before the outer tunnel, whose ``Y`` would then
    # find the inner new section's first L-main place, right ahead of it, taken (asynchronous,
    # drop 0.3, seed 3, left: it called its turn off).  The alt-frontend one slice on holds.
    if status == o.ALT_FRONT and k >= 1:
        if k == 1 and (m.phase != 0 or ctx.asking(OPPOSITE[m.fwd], o.STOP_BEING_FRONTEND)):
            return (0,)
    elif status != o.TRUE_FRONT or k < 2:
        return (0,)
    if m.pending is None:
        m.pending = (count, turn)
    if side_k(m) < 0:
        _set_bits(m, _TENT, k + 1)
    ctx.stay_awake()
    return (1,)


# -- more than two tunnels side by side, and a grid of them (N x M, the cube of side 8) --------
J_GPREP = 19  # (J_GPREP, k, count, turn, rev): a prep across, from a tunnel told or asked at its
# slice to the one inside it at the same slice (relayed by the L-child-2 between them), and on
# along that one, L-main to L-main: could it turn ``k`` slices on?  (1,): yes, and it holds (its
# tentative count, handed on in INIT-LMAIN, keeps its alt-frontend one slice before the turning
# slice); (0,): no.  Nothing is committed by it; a tunnel with another inside it asks that one
# (``k + 2``) before it answers.  With a sixth element (1), from behind: the L-main behind had
# nobody of the tunnel inside it at its slice, so this one asks that tunnel across too.
_GPA = 31  # L-main flags, 2 bits: its J_GPREP passed on along its tunnel (1 asked, 2 yes, 3 no)
_GPL = 36  # L-main flags, 2 bits: its J_GPREP across to the tunnel inside it (1, 2, 3)
_GPL_FACE = 1 << 38  # L-main flags: that one asked on ``side`` (else on ``-side``)
_LUP = 39  # L-main flags, 2 bits: a middle level's J_LPREP passed on to the level above
_GPL_ON = 1 << 33  # L-main flags: its J_GPREP across handed on ahead (nobody of the tunnel inside
# it at its slice): asked along with a sixth element, the L-main ahead asks across at its slice
_GPL_NOBODY = 1 << 34  # L-main flags: the last answer across was nobody's (no L-group there)
_GP_NOBODY = 1 << 48  # L-child-2 ``relaying``: a relayed J_GPREP found no L-group outward
NOBODY = -1  # the answer (NOBODY,) of an L-child-2 to a J_GPREP: no L-group of that tunnel here
_GP_OUT, _GP_IN = 44, 46  # L-child-2 ``relaying`` bits: a relayed J_GPREP, each way
# Counts of lane ``k`` (``2 k`` slices on) in fields of 8 bits, above every other flag (bit 35
# free): up to 128 tunnels side by side.  INIT-LMAIN sends the tentative
# count as a body int of its own (:func:`gtent_on`): a body int is 32 bits, the flags are not.
_GK_BITS = 255
_GTENT = 41  # L-main flags, 8 bits: k + 1 of the tentative count a J_GPREP found (1 holds)
_GPA_KEY = 49  # L-main flags, 8 bits: k + 1 of its J_GPREP passed on (a later decision's: another)


def gtent_k(m) -> int:
    """The tentative count a J_GPREP left with ``m`` (-1: none)."""
    return (m.flags >> _GTENT & _GK_BITS) - 1


def gtent_on(m) -> int:
    """INIT-LMAIN's second count from the true-frontend ``m``: the tentative count a J_GPREP
    left, one slice on (0: none).  Sent as a body int of its own: the flags it lives in are
    wider than the wire's 32-bit ints (:func:`with_gtent` puts it back)."""
    g = gtent_k(m)
    return g if m.pending is not None and g >= 1 and side_k(m) < 0 else 0


def init_counts(m) -> tuple:
    """What a true-frontend ``m`` with a turn pending hands on in INIT-LMAIN after its turn: the
    side-by-side or two by two's countdown in flags (:func:`side_on`) and a grid's tentative
    count (:func:`gtent_on`); nothing when it holds none of them."""
    if m.flags >> _SIDE_K & 3 or m.flags >> _TENT & 3 or m.flags >> _GTENT & _GK_BITS:
        return (side_on(m), gtent_on(m))
    return ()


def with_gtent(flags: int, g: int) -> int:
    """A new L-main's flags with the count :func:`gtent_on` handed on."""
    return flags | g << _GTENT if 1 <= g <= _GK_BITS else flags


def prep_across(m: LMain, ctx, count: int, turn: int, k: int = 4, hand_on: bool = False):
    """Before a tunnel told or asked at its slice (J_SIDE with countdown 2, or a J_GPREP with
    ``k - 2``) answers, the tunnel inside it, if any, is asked at the same slice whether it can
    turn ``k`` slices on (J_GPREP), so that a no anywhere is a no before anyone is committed.
    True: nobody inside, or it said yes; None: waiting; (0,): it said no; with ``hand_on``,
    False: waiting, and that tunnel has no L-group at this slice (nobody there, a free module,
    or the L-child-2 between them found none: :func:`grid_prep` hands the question on)."""
    inner = o.HAS_LEFT if toward(m, turn) == o.HAS_RIGHT else o.HAS_RIGHT
    if not m.flags & inner:
        return True
    state = _side_state(m, _GPL)
    if state == 2:
        return True
    if state == 3:
        return (0,)
    face = m.side if inner == o.HAS_RIGHT else OPPOSITE[m.side]
    nobody = not ctx.touching(face) or m.flags & _GPL_NOBODY
    m.flags &= ~_GPL_NOBODY
    if state == 0 or not ctx.asking(face, o.JUNCTION):
        if k + 1 > _GK_BITS:
            return (0,)  # (more lanes than the tentative count's bits hold)
        ctx.ask(face, o.JUNCTION, (J_GPREP, k, count, turn, m.rev))
        _set_bits(m, _GPL, 1)
        m.flags = m.flags | _GPL_FACE if face == m.side else m.flags & ~_GPL_FACE
    ctx.stay_awake()
    return False if hand_on and nobody else None


def grid_prep(m: LMain, ctx, face: int, body: tuple):
    """J_GPREP to an L-main: from the side (the tunnel outside it), the tunnel inside it first
    (:func:`prep_across`); then, as a J_SIDE prep, along its own tunnel to its front: yes if the
    front can still turn ``k`` slices on from here (an alt-frontend at most one slice before the
    turning slice that has not asked to take the front, or a true-frontend two or more before),
    which then holds there (its tentative count); nothing else changes.  With nobody of the
    tunnel inside it at its slice and L-mains ahead, the question across goes on ahead with the
    one along (a sixth element: the L-main ahead, asked so from behind, asks across too)."""
    _, k, count, turn, rev = body[:5]
    if rev != m.rev or count != m.turn + 1:
        return (0,)
    if _side_state(m, _GPA) == 1 and (m.flags >> _GPA_KEY & _GK_BITS) > k + 1:
        # The prep of a slice the decider has passed (a later slice's asks this L-main a larger
        # count): no at once.  Both passed on ahead, the two took turns at the one state of the
        # L-mains ahead, and neither was answered (box 8 x 12 x 4, S, synchronous, drop 0.3,
        # seed 2, right).
        return (0,)
    same = (m.flags >> _GPA_KEY & _GK_BITS) == k + 1  # its prep along is this one's
    across = True
    if face != OPPOSITE[m.fwd] and face != m.fwd or len(body) == 6:
        # From the side, or handed on from behind (the L-main behind had nobody of the tunnel
        # inside it at its slice): across first.
        if not (same and m.flags & _GPL_ON):
            across = prep_across(m, ctx, count, turn, k + 2, True)
    status = m.status
    # (A backend passes it on too: the tunnel's front is ahead of it.  In a short robot an
    # inner lane's back can be at the asking slice: said no, the decider passed slice after
    # slice, and a right turn of box 4 x 10 x 4 stopped.)
    ahead = status == o.MIDDLE or status == o.BACKEND or status == o.BACKEND_CLEAR
    ahead = ahead or (status == o.TRUE_FRONT and m.phase == 1)  # F_ASKED
    if across is not True and not (ahead and k >= 1):
        return None if across is False else across  # a front: once the tunnel inside says yes
    if status == o.TRUE_FRONT and ctx.asking(m.fwd, o.INIT_LMAIN):
        return None  # the L-main ahead is being made: asked once it is
    if ahead and k >= 1:
        # Along its tunnel and across at once (one after the other, the preps of six side by
        # side took over 200 steps with nothing moving: box 8 x 12 x 4, a second turn), and
        # answered once both have: yes on two yeses, else no.
        state = _side_state(m, _GPA) if same else 0
        if not same:
            m.flags &= ~_GPL_ON
        if across is False and state != 3:
            # Nobody of the tunnel inside it at this slice: after a turn the lanes' ends lie
            # rows apart (lane k's section begins about 2 k rows behind the outer one's), and
            # with seven or more lanes the one inside may begin past this slice, where it never
            # comes (box 8 x 14 x 2, an S: the second turn never acknowledged).  The question
            # across is handed on ahead with the one along: the L-main ahead asks across at its
            # slice (``k - 1`` on from there), and its answer is for both.
            ctx.cancel(m.side if m.flags & _GPL_FACE else OPPOSITE[m.side], o.JUNCTION)
            _set_bits(m, _GPL, 0)
            m.flags |= _GPL_ON
            state = 0
        if m.flags & _GPL_ON:
            across = True
        if state == 0 or (state == 1 and not ctx.asking(m.fwd, o.JUNCTION)):
            on = (1,) if m.flags & _GPL_ON else ()
            ctx.ask(m.fwd, o.JUNCTION, (J_GPREP, k - 1, count, turn, rev) + on)
            _set_bits(m, _GPA, 1)
            m.flags = m.flags & ~(_GK_BITS << _GPA_KEY) | (k + 1) << _GPA_KEY
            return None
        if state == 3 and (across is None or across is False):
            # No ahead: no, whatever the lane inside it says (it may have no L-group at this
            # slice: the ends of six lanes after a turn lie rows apart, and the question
            # across went unanswered, asynchronous, drop 0.3, seed 2, box 8 x 12 x 4, S).
            ctx.cancel(m.side if m.flags & _GPL_FACE else OPPOSITE[m.side], o.JUNCTION)
            _set_bits(m, _GPL, 0)
            return (0,)
        if state == 1 or across is None:
            return None
        return (1 if state == 2 and across is True else 0,)
    if status == o.ALT_FRONT and k >= 1:
        if k == 1 and (m.phase != 0 or ctx.asking(OPPOSITE[m.fwd], o.STOP_BEING_FRONTEND)):
            return (0,)
    elif status != o.TRUE_FRONT or k < 2:
        return (0,)
    if k + 1 > _GK_BITS:
        return (0,)
    if m.pending is None:
        m.pending = (count, turn)
    if side_k(m) < 0:
        m.flags = m.flags & ~(_GK_BITS << _GTENT) | (k + 1) << _GTENT
    ctx.stay_awake()
    return (1,)


def grid_reply(m: LMain, ctx, face: int, body: tuple) -> bool:
    """The answers to an L-main's J_GPREP, along its tunnel or across (True if it was one)."""
    if face == m.fwd and _side_state(m, _GPA) == 1:
        shift = _GPA
    elif _side_state(m, _GPL) == 1 and face == (
        m.side if m.flags & _GPL_FACE else OPPOSITE[m.side]
    ):
        shift = _GPL
    else:
        return False
    if len(body) != 1 or body[0] == NOBODY:
        _set_bits(m, shift, 0)  # nobody of an L-group there yet: asked again
        if shift == _GPL:
            m.flags |= _GPL_NOBODY  # (:func:`prep_across` tells :func:`grid_prep`)
    else:
        _set_bits(m, shift, 2 if body[0] == 1 else 3)
    ctx.stay_awake()
    return True


__all__ = [
    "Headless",
    "JunctionG",
    "Puller",
    "DualChild",
    "Pusher",
    "RightG",
    "TempChild",
    "child_question",
    "deciding_reply",
    "headless_question",
    "hold",
    "may_turn",
    "start",
    "turned",
]
