"""Requests around the turn of seven or more tunnels side by side (issue 7; docs/turns.md, "Seven
or more side by side: the prep across handed on").

After a turn, lane ``k``'s new section begins about ``2 k`` rows behind the outer one's, so the
lanes' ends lie rows apart; with seven or more lanes of eight slices a lane inside another may
begin past the slice where the second turn's prep asks it across (J_GPREP), and nobody of it is
ever there: an S (the second turn the other way) and a right turn, a reversal and a left turn
stopped, the second turn never acknowledged.  An L-main with L-mains ahead of it that finds
nobody of the lane inside it at its slice now hands the question across on ahead with its
question along (a sixth element): the L-main ahead asks across at its slice, one slice less on.

Whole runs of the routes sweep's families (``route``, tests/test_steer_around_turns.py: every
leg done, every request acknowledged, no violation, no deadlock, front skew at most 1, the trace
verified) and the rule one message at a time.
"""

from __future__ import annotations

import pytest
from test_roles import FakeContext
from test_steer_around_turns import TURNS, acted_once, route

from robomotion_actors.physics.lattice import NX, NY, PX, PY, PZ
from robomotion_actors.roles import LMain
from robomotion_actors.roles import orders as o
from robomotion_actors.roles import turn as turn_roles

# Serial and synchronous, and asynchronous with message loss 0.3.
MODELS = [("serial", 0.0), ("synchronous", 0.0), ("asynchronous", 0.3)]
IDS = ["serial", "synchronous", "asynchronous-drop-0.3"]


@pytest.mark.parametrize("turn", TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_seven_tunnels_side_by_side_turn_twice_in_an_s(model, drop, turn, tmp_path):
    """Box 8 x 14 x 2 (seven lanes, any request around the turn refused before): a turn, 5 along
    the new axis, a turn the other way, 4 on, reversed, 4 back.  The second turn's decider is
    the lane whose section lies furthest back, and the innermost lane's section began past its
    slice (every run of it stopped): clean now, every L-main having acted on each request
    once."""
    sims: list = []
    route("s", (8, 14, 2), model, drop, turn, tmp_path, sims=sims)
    acted_once(sims[0], "s")


@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_eight_tunnels_side_by_side_turn_right_reverse_and_turn_left(model, drop, tmp_path):
    """Box 8 x 16 x 2: a right turn, 4 along the new axis, reversed, 4 back, a left turn, 4 on.
    Reversed, the outer lane of the left turn is the right turn's outer one, and the lanes inside
    it lie further on: the prep across through an L-child-2 at a lane's backend found nobody
    outward (every run of it stopped).  Clean now (the L-child-2 says nobody is there, and its
    L-main hands the question on ahead)."""
    sims: list = []
    route("turn-reverse-turn", (8, 16, 2), model, drop, "turn-right", tmp_path, sims=sims)
    acted_once(sims[0], "turn-reverse-turn")


J = o.JUNCTION
PREP = (turn_roles.J_GPREP, 4, 2, o.LEFT, 0)  # from the lane outside, 4 slices on
ACROSS = (NY, J, (turn_roles.J_GPREP, 6, 2, o.LEFT, 0))  # to the lane inside it (at -side)
ALONG = (PX, J, (turn_roles.J_GPREP, 3, 2, o.LEFT, 0))
HANDED = (PX, J, (turn_roles.J_GPREP, 3, 2, o.LEFT, 0, 1))  # along, and across from there


def middle(status: int = o.MIDDLE) -> LMain:
    """An L-main of a middle lane (tunnels on both sides) facing +x, after one turn; a left turn
    (to +y, its ``side``) asked: the lane outside it at +y, the one inside at -y."""
    m = LMain(PX, PY, PZ, status, o.HAS_LEFT | o.HAS_RIGHT, initialized=True)
    m.turns = 1  # one turn done: this request is the second
    return m


def test_a_prep_across_finding_nobody_of_the_lane_inside_is_handed_on_ahead():
    """J_GPREP from the lane outside to an L-main behind its tunnel's front whose inner side has
    nobody (the lane inside begins further on): it gives the question across up and asks the
    L-main ahead along with a sixth element, whose answer is then its answer for both; a free
    module there is nobody too.  The L-main ahead, asked so from behind, asks across at its
    slice (``k - 1`` on from there, ``k + 1`` for the lane inside) and along, and answers once
    both have; asked without it, only along, as before.  A front with nobody inside waits,
    asking across, as before (the lane inside may still come up to it)."""
    for answer in ((1,), (0,)):
        m = middle()
        ctx = FakeContext(touching=(PX, NX, PY))  # nobody at -y
        assert m.on_question(ctx, PY, J, PREP) is None
        assert ctx.asked == [ACROSS, HANDED] and ctx.cancelled == [(NY, J)]
        m.on_reply(ctx, PX, J, answer)
        assert m.on_question(ctx, PY, J, PREP) == answer
        assert ctx.asked == [ACROSS, HANDED]  # nothing asked across again
    # A free module at -y (its order in the answer): nobody of an L-group either.
    m = middle()
    ctx = FakeContext(touching=(PX, NX, PY, NY))
    assert m.on_question(ctx, PY, J, PREP) is None
    assert ctx.asked == [ACROSS, ALONG]
    m.on_reply(ctx, NY, J, (0, o.FORWARD, 1))
    assert m.on_question(ctx, PY, J, PREP) is None
    assert ctx.asked[-1] == HANDED and ctx.cancelled == [(NY, J)]
    m.on_reply(ctx, PX, J, (1,))
    assert m.on_question(ctx, PY, J, PREP) == (1,)
    # The L-main ahead, asked from behind with the sixth element: across and along at once.
    ahead = middle()
    ctx = FakeContext(touching=(PX, NX, PY, NY))
    handed = HANDED[2]
    assert ahead.on_question(ctx, NX, J, handed) is None
    across = (NY, J, (turn_roles.J_GPREP, 5, 2, o.LEFT, 0))
    assert ctx.asked == [across, (PX, J, (turn_roles.J_GPREP, 2, 2, o.LEFT, 0))]
    ahead.on_reply(ctx, PX, J, (1,))
    assert ahead.on_question(ctx, NX, J, handed) is None  # across: still out
    ahead.on_reply(ctx, NY, J, (1,))
    assert ahead.on_question(ctx, NX, J, handed) == (1,)
    plain = middle()
    ctx = FakeContext(touching=(PX, NX, PY, NY))
    assert plain.on_question(ctx, NX, J, handed[:5]) is None
    assert ctx.asked == [(PX, J, (turn_roles.J_GPREP, 2, 2, o.LEFT, 0))]  # along only
    # A front (nothing ahead to hand it to) with nobody inside: it waits and asks across.
    front = middle(o.ALT_FRONT)
    ctx = FakeContext(touching=(NX, PY))
    assert front.on_question(ctx, PY, J, PREP) is None
    assert ctx.asked == [ACROSS] and not ctx.cancelled
    assert front.on_question(ctx, PY, J, PREP) is None


def test_the_l_child_2_between_two_lanes_says_nobody_is_outward_behind_the_front():
    """An L-child-2 relaying its L-main's J_GPREP outward (the lane inside at its ``side``, as
    in a right turn): behind its tunnel's front, with nobody outward or a free module there (the
    lane outward has no L-group at this slice), it answers (NOBODY,), and asks again the next
    time; at the front it waits, as before."""
    question = (turn_roles.J_GPREP, 6, 2, o.RIGHT, 0)
    for status in (o.MIDDLE, o.BACKEND):
        child = turn_roles.LChild2(status, PX, PY, PZ)
        ctx = FakeContext(touching=(NY,))
        assert child.on_question(ctx, NY, J, question) == (turn_roles.NOBODY,)
        assert not ctx.asked
    child = turn_roles.LChild2(o.ALT_FRONT, PX, PY, PZ)
    assert child.on_question(FakeContext(touching=(NY,)), NY, J, question) is None
    child = turn_roles.LChild2(o.MIDDLE, PX, PY, PZ)
    ctx = FakeContext(touching=(NY, PY))
    assert child.on_question(ctx, NY, J, question) is None
    assert ctx.asked == [(PY, J, question)]
    child.on_reply(ctx, PY, J, (0, o.FORWARD, 1))  # a free module outward
    assert child.on_question(ctx, NY, J, question) == (turn_roles.NOBODY,)
    assert child.on_question(ctx, NY, J, question) is None  # asked again
    assert len(ctx.asked) == 2
    child.on_reply(ctx, PY, J, (1,))
    assert child.on_question(ctx, NY, J, question) == (1,)
    # The L-main that asked it (the lane inside at +y: a right turn) hands the prep on ahead.
    m = LMain(PX, PY, PZ, o.MIDDLE, o.HAS_LEFT | o.HAS_RIGHT, initialized=True)
    m.turns = 1
    ctx = FakeContext(touching=(PX, NX, PY, NY))
    prep = (turn_roles.J_GPREP, 4, 2, o.RIGHT, 0)
    assert m.on_question(ctx, NY, J, prep) is None
    m.on_reply(ctx, PY, J, (turn_roles.NOBODY,))
    assert m.on_question(ctx, NY, J, prep) is None
    assert ctx.asked[-1] == (PX, J, (turn_roles.J_GPREP, 3, 2, o.RIGHT, 0, 1))
    assert (PY, J) in ctx.cancelled
