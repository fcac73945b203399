"""CHANGE-DIRECTION of a grid of tunnels: four or more stacked (box a x 2 x 8), and N side by side
by M stacked (boxes a x 6 x 4, a x 4 x 6, and the cube of side 8, 4 x 4 tunnels; roles/turn.py,
docs/turns.md "A grid of tunnels").  The bottom outer tunnel decides for all: it asks everyone
first, committing nobody (J_LPREP up its column, each level asking the one above and the tunnel
beside it, J_SIDE prep, each tunnel with another inside it asking that one, J_GPREP), then commits
the inner bottom tunnel (which asks the one inside it before it agrees) and only on its yes its
column (J_LEVEL, top-down); each tunnel's ``Y`` then tells the one inside it at its level, 2
slices on.

Whole runs in every execution model, with and without message loss, every move checked by the
authority and the monitors and the trace by ``robomotion trace verify`` (the checks:
tests/test_turns_wideN.py :func:`check_turned`); and the prep's rules one message at a time.
"""

from __future__ import annotations

import pytest
from test_roles import FakeContext
from test_turns_wideN import IDS, MODELS, TURNS, check_turned, turned_route

from protocols import codec
from robomotion_actors.physics.lattice import NX, NY, NZ, PX, PY, PZ
from robomotion_actors.roles import LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.scenario import Scenario


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_four_stacked_tunnels_turn_at_one_slice_and_travel_on_stacked(
    model, faults, kind, leg, tmp_path
):
    """Box 8 x 2 x 8, +x 3, then 8 units along the new axis: the four junctions at the slice of
    the bottom's ``Y``, and afterwards every level in its own two layers of the new section."""
    sides = (8, 2, 8)
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run)


@pytest.mark.parametrize("sides", [(8, 6, 4), (8, 4, 6)], ids=["3x2", "2x3"])
@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_three_by_two_and_two_by_three_tunnels_turn_and_travel_on_aligned(
    model, faults, kind, leg, sides, tmp_path
):
    """Boxes 8 x 6 x 4 and 8 x 4 x 6: lane ``k`` (from the outer one) turns ``2 k`` slices after
    the decider, every level of it at one slice, and afterwards every tunnel in its own
    cross-section of the new frame.  With message loss the backs may be three rows apart when
    the route is done (the top level comes apart first: asynchronous, drop 0.3, seed 1, right,
    2 x 3, the inner top tunnel's back three rows on from the outer bottom one's; 1 seed in 12,
    the others 1 or 2, as before docs/neighbours.md's change shifted the random stream)."""
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run, ends=3 if faults.get("drop") else 2)


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_the_cube_of_side_8_turns_and_travels_on_in_sixteen_aligned_tunnels(
    model, faults, kind, leg, tmp_path
):
    """The cube of side 8 (4 x 4 tunnels), +x 3, then 8 units along the new axis: the four
    lanes' junctions at ``d``, ``d + 2``, ``d + 4``, ``d + 6``, the four levels of each at one
    slice, and afterwards each of the sixteen tunnels in its own two columns and two layers,
    their ends along the new axis at most three rows apart (the back of the lane furthest in,
    whose section began six rows further back, may still be coming in with message loss)."""
    sides = (8, 8, 8)
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run, ends=3)


def test_requests_around_a_turn_are_taken_up_to_six_side_by_side_or_two_high():
    """The scenario takes any request around a turn (a reversal, two, a second turn, a turn
    after a reversal) of the cubes of side 8, 10 and 12, of a box a x 6 x 4, of five by four,
    of up to six side by side any number stacked (seven, eight, twelve, twenty stacked, six by
    seven), and of any number side by side one or two high (seven, eight and nine in a line,
    seven and eight by two, short lines of six and eight); tests/test_steer_around_turns.py and
    test_steer_around_wide_turns.py run some.  Of the cube of side 14, eight by four and seven
    by three, a turn alone (eight by four stopped once in 72 runs around its turn)."""
    turn, reverse = {"request": "turn-left", "at": 3}, {"request": "reverse", "at": 90}
    around = (
        [turn, reverse],
        [turn, {"request": "turn-right", "at": 90}],
        [turn, reverse, {"request": "reverse", "at": 120}],
        [{"request": "reverse", "at": 3}, {"request": "turn-left", "at": 90}],
    )
    for world in (
        {"size": 8},
        {"size": 10},
        {"shape": "box", "sides": [8, 6, 4]},
        {"shape": "box", "sides": [8, 10, 8]},
        {"size": 12},
        {"shape": "box", "sides": [8, 12, 4]},
        {"shape": "box", "sides": [8, 12, 2]},
        {"shape": "box", "sides": [8, 2, 12]},
        {"shape": "box", "sides": [8, 2, 14]},
        {"shape": "box", "sides": [8, 2, 16]},
        {"shape": "box", "sides": [8, 4, 14]},
        {"shape": "box", "sides": [8, 4, 24]},
        {"shape": "box", "sides": [8, 12, 14]},
        {"shape": "box", "sides": [4, 2, 40]},
        {"shape": "box", "sides": [8, 14, 2]},
        {"shape": "box", "sides": [8, 16, 2]},
        {"shape": "box", "sides": [8, 16, 4]},
        {"shape": "box", "sides": [10, 18, 2]},
        {"shape": "box", "sides": [4, 12, 2]},
        {"shape": "box", "sides": [6, 16, 2]},
    ):
        for control in around:
            Scenario.from_dict({"world": world, "control": control})
    for world in (
        {"size": 14},
        {"shape": "box", "sides": [8, 16, 8]},
        {"shape": "box", "sides": [8, 14, 6]},
    ):
        Scenario.from_dict({"world": world, "control": [turn]})
        for control in around:
            with pytest.raises(ValueError, match=r"up to six tunnels side by side \(any number"):
                Scenario.from_dict({"world": world, "control": control})


def test_turns_of_up_to_128_tunnels_side_by_side_and_any_number_stacked_are_accepted():
    """The scenario takes a turn of any robot up to a hundred and twenty-eight tunnels side by
    side, any number stacked (the cubes of side 14, 16 and 20, seven and eight by anything, lines
    of nine and more among them: swept up to the cube of side 16 and lines of twelve), not of 129
    side by side (the roles count lane ``k``'s prep, ``2 k``, in eight bits). (Two or more high,
    in a robot at least as long as its lanes: ``test_turns.py``.)"""
    turn_at = [{"request": "turn-left", "at": 3}]
    for sides in (
        [8, 10, 2],
        [8, 12, 12],
        [8, 14, 4],
        [8, 4, 14],
        [8, 16, 4],
        [8, 16, 8],
        [8, 14, 14],
        [10, 18, 2],
        [8, 2, 24],
        [128, 256, 2],
        [8, 2, 300],
    ):
        Scenario.from_dict({"world": {"shape": "box", "sides": sides}, "control": turn_at})
    for size in (10, 12, 14, 16, 20):
        Scenario.from_dict({"world": {"size": size}, "control": turn_at})
    for sides in ([8, 258, 2], [8, 258, 4], [4, 300, 300]):
        with pytest.raises(ValueError, match="up to 128 tunnels side by side"):
            Scenario.from_dict({"world": {"shape": "box", "sides": sides}, "control": turn_at})


# -- the prep, one message at a time (left turn: facing +x with +z up, left is +y; the outer
# tunnel at +side, the ones inside it at -side) ---------------------------------------------------


def test_a_grid_prep_from_the_side_asks_the_tunnel_inside_and_along_at_once():
    """J_GPREP (countdown 4) from the outer side to a middle L-group with a tunnel inside it: it
    asks that one J_GPREP with 6 (its -side face) and passes the prep on along its own tunnel
    (countdown 3) in the same turn (one after the other, six side by side took over 200 steps
    with no move: docs/turns.md, "Requests around the turn of six by two: the preps"), and
    answers once both have; nothing is committed (no countdown, neighbours kept)."""
    main = LMain(PX, PY, PZ, o.MIDDLE, o.initial_flags(o.HAS_LEFT | o.HAS_RIGHT), True)
    ctx = FakeContext(touching=(PX, NX, PY, NY, PZ))
    word = (turn.J_GPREP, 4, 1, o.LEFT, 0)
    assert main.on_question(ctx, PY, o.JUNCTION, word) is None
    assert ctx.asked == [
        (NY, o.JUNCTION, (turn.J_GPREP, 6, 1, o.LEFT, 0)),
        (PX, o.JUNCTION, (turn.J_GPREP, 3, 1, o.LEFT, 0)),
    ]
    main.on_reply(ctx, NY, o.JUNCTION, (1,))
    assert main.on_question(ctx, PY, o.JUNCTION, word) is None  # along: still out
    main.on_reply(ctx, PX, o.JUNCTION, (1,))
    assert main.on_question(ctx, PY, o.JUNCTION, word) == (1,)
    assert turn.side_k(main) < 0 and main.flags & o.HAS_LEFT and main.flags & o.HAS_RIGHT
    # A no from inside is a no, once the answer along has come.
    main = LMain(PX, PY, PZ, o.MIDDLE, o.initial_flags(o.HAS_LEFT | o.HAS_RIGHT), True)
    ctx = FakeContext(touching=(PX, NX, PY, NY, PZ))
    main.on_question(ctx, PY, o.JUNCTION, word)
    main.on_reply(ctx, NY, o.JUNCTION, (0,))
    assert main.on_question(ctx, PY, o.JUNCTION, word) is None
    main.on_reply(ctx, PX, o.JUNCTION, (1,))
    assert main.on_question(ctx, PY, o.JUNCTION, word) == (0,)


def test_a_grid_prep_holds_the_front_one_slice_before_its_turning_slice():
    """At the front, J_GPREP answers as a J_SIDE prep: an alt-frontend with countdown 1 that has
    not asked to take the front says yes and takes the turn pending with a tentative count 0+1,
    which holds it: above another level it does not take the front on the word below
    (J_BELOW) until told its countdown; with countdown 0 it says no."""
    up = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(o.HAS_BELOW | o.HAS_RIGHT), True)
    ctx = FakeContext(touching=(PX, NX, PY, PZ, NZ))
    assert up.on_question(ctx, NX, o.JUNCTION, (turn.J_GPREP, 1, 1, o.LEFT, 0)) == (1,)
    assert up.pending == (1, o.LEFT) and turn.gtent_k(up) == 1 and turn.held(up)
    up.on_reply(ctx, NZ, o.JUNCTION, (1, o.TRUE_FRONT))  # J_BELOW: the level below has passed
    assert up.phase == 0
    ctx.asked.clear()
    up.on_tick(ctx)
    assert not any(k == o.STOP_BEING_FRONTEND for _, k, _ in ctx.asked)
    late = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(o.HAS_BELOW), True)
    assert late.on_question(ctx, NX, o.JUNCTION, (turn.J_GPREP, 0, 1, o.LEFT, 0)) == (0,)


# -- five or more side by side or stacked ----------------------------------------------------------


@pytest.mark.parametrize("sides", [(8, 10, 2), (8, 2, 10)], ids=["5x1", "1x5"])
@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_five_tunnels_side_by_side_or_five_stacked_turn_and_travel_on_aligned(
    model, faults, kind, leg, sides, tmp_path
):
    """Boxes 8 x 10 x 2 (lane 4's countdown 8: more than the three bits the tentative count had)
    and 8 x 2 x 10: lane ``k`` turns ``2 k`` slices after the decider, the five levels of a
    column at one slice, and afterwards every tunnel in its own cross-section of the new frame,
    their ends along the new axis at most three rows apart (as the cube of side 8's: lane 4's
    new section began eight rows further back than lane 0's; with drop 0.3 its back, serial,
    right, seed 1, was still three rows behind)."""
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run, ends=3)


def test_a_grid_prep_carries_a_countdown_of_a_lane_far_inside():
    """Lane 4 (five side by side) is asked J_GPREP 8 by lane 3; lane 3, asked 6, asks the lane
    inside it 8 (before: a no, the count did not fit).  At a true-frontend a countdown of 61
    (lane 31, the 32nd) is held as its tentative count and handed on in INIT-LMAIN one slice
    on."""
    main = LMain(PX, PY, PZ, o.MIDDLE, o.initial_flags(o.HAS_LEFT | o.HAS_RIGHT), True)
    ctx = FakeContext(touching=(PX, NX, PY, NY, PZ))
    assert main.on_question(ctx, PY, o.JUNCTION, (turn.J_GPREP, 6, 1, o.LEFT, 0)) is None
    assert ctx.asked == [
        (NY, o.JUNCTION, (turn.J_GPREP, 8, 1, o.LEFT, 0)),
        (PX, o.JUNCTION, (turn.J_GPREP, 5, 1, o.LEFT, 0)),
    ]
    main.on_reply(ctx, NY, o.JUNCTION, (1,))
    ctx.asked.clear()
    assert main.on_question(ctx, PY, o.JUNCTION, (turn.J_GPREP, 6, 1, o.LEFT, 0)) is None
    assert ctx.asked == [(PX, o.JUNCTION, (turn.J_GPREP, 5, 1, o.LEFT, 0))]
    front = LMain(PX, PY, PZ, o.TRUE_FRONT, o.initial_flags(o.HAS_RIGHT), True)
    ctx = FakeContext(touching=(NX, PY, PZ))
    assert front.on_question(ctx, NX, o.JUNCTION, (turn.J_GPREP, 61, 1, o.LEFT, 0)) == (1,)
    assert front.pending == (1, o.LEFT) and turn.gtent_k(front) == 61
    # INIT-LMAIN hands it on as a body int of its own (the wire's are 32 bits, the flags wider).
    handed, count = turn.side_on(front), turn.gtent_on(front)
    assert count == 61 and 0 <= handed < 1 << 31
    question = (1, o.INIT_LMAIN, 7, (PX, PY, PZ, o.HAS_RIGHT, 0, 0, 1, o.LEFT, handed, count))
    assert codec.decode(codec.encode(question)) == question  # (the wire takes it)
    flags = turn.with_gtent(o.initial_flags(o.HAS_RIGHT) | handed, count)
    after = LMain(PX, PY, PZ, o.ALT_FRONT, flags, True)
    assert turn.gtent_k(after) == 60 and turn.side_k(after) < 0 and turn.tent_k(after) < 0


# -- the cube of side 10 (five by five): the prep asks up and across at once ----------------------


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(
    ("model", "faults"), [("serial", {"drop": 0.3}), ("synchronous", {"drop": 0.3})],
    ids=["serial-drop-0.3", "synchronous-drop-0.3"],
)  # fmt: skip
def test_the_cube_of_side_10_turns_and_travels_on_in_twenty_five_aligned_tunnels(
    model, faults, kind, leg, tmp_path
):
    """The cube of side 10 (5 x 5 tunnels, box 8 x 10 x 10), +x 3, then 8 units along the new
    axis, with message loss: lane ``k``'s junctions at ``d + 2 k``, the five levels of each at one
    slice, and afterwards each of the twenty-five tunnels in its own cross-section of the new
    frame, their ends at most three rows apart.  (Its prep, asked level after level, outlasted the
    watchdog: synchronous, drop 0.3, seed 2, right; seed 1 here.)"""
    sides = (8, 10, 10)
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run, ends=3)


# -- six by anything: the cube of side 12's cross-section ----------------------------------------


SIX = [("serial", {}), ("synchronous", {}), ("asynchronous", {"drop": 0.3})]


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(
    ("model", "faults"), SIX, ids=["serial", "synchronous", "asynchronous-drop-0.3"]
)
def test_six_tunnels_side_by_side_two_high_turn_and_travel_on_aligned(
    model, faults, kind, leg, tmp_path
):
    """Box 8 x 12 x 4 (six by two tunnels, refused before: the cheapest turn of six or more one
    way and two or more the other; lane 5's prep across carries countdown 10), +x 3, then 8 along
    the new axis: lane ``k``'s junctions at ``d + 2 k``, both levels of each at one slice, and
    afterwards each of the twelve tunnels in its own cross-section of the new frame, their ends
    at most three rows apart (lane 5's new section began ten rows behind lane 0's)."""
    sides = (8, 12, 4)
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run, ends=3)


# -- eight side by side and more: the inner lanes of a right turn do not lead ------------------


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(
    ("model", "faults"), SIX, ids=["serial", "synchronous", "asynchronous-drop-0.3"]
)
def test_eight_tunnels_side_by_side_two_high_turn_and_travel_on_aligned(
    model, faults, kind, leg, tmp_path
):
    """Box 8 x 16 x 4 (eight by two tunnels, refused before: a right turn stopped, the lanes
    a slice ahead of each other while the outer one decided, so that no slice had an L-group of
    every lane for the prep; now an inner lane of a right turn takes the front only once the
    lane outside it has: docs/turns.md, "Eight side by side and more"), +x 3, then 8 along the
    new axis: lane ``k``'s junctions at ``d + 2 k``, both levels of each at one slice, and
    afterwards each of the sixteen tunnels in its own cross-section of the new frame, their
    ends at most six rows apart (lane 7's new section began fourteen rows behind lane 0's; 4 to
    6 apart in these runs, backs and fronts)."""
    sides = (8, 16, 4)
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run, ends=6)


def test_the_l_child_2_outside_an_inner_lane_of_a_right_turn_says_yes_once_past_the_front():
    """J_PROBE from the tunnel at its ``side`` (the inner lane of a right turn) to the L-child-2
    of the lane outside it: no while its L-group is the alt-frontend (the inner lane would lead
    by a slice), yes once it is the true-frontend or a middle L-group; asked from its L-main it
    still goes on outward."""
    for status, answer in ((o.ALT_FRONT, (0,)), (o.TRUE_FRONT, (1,)), (o.MIDDLE, (1,))):
        child = turn.LChild2(status, PX, PY, PZ)
        assert child.on_question(FakeContext(), PY, o.JUNCTION, (turn.J_PROBE,)) == answer
    child = turn.LChild2(o.ALT_FRONT, PX, PY, PZ)
    ctx = FakeContext(touching=(PY, NY))
    assert child.on_question(ctx, NY, o.JUNCTION, (turn.J_PROBE,)) is None
    assert (PY, o.JUNCTION, (turn.J_PROBE,)) in ctx.asked


def test_a_middle_level_asks_up_and_across_at_once_and_answers_on_both():
    """J_LPREP from below to a middle level of the outer column (a level above it, a lane inside
    it): it asks the level above (J_LPREP) and the lane inside it (the J_SIDE prep) in the same
    turn, and answers only once both have: yes on two yeses; a no across while the level above
    is still out waits for that answer, then is a no.  A free module in its L-child-1's place
    (its order in the answer) is asked again, not taken for a no."""
    flags = o.initial_flags(o.HAS_ABOVE | o.HAS_BELOW | o.HAS_LEFT)
    word = (turn.J_LPREP, 1, o.LEFT, 0)
    across = (NY, o.JUNCTION, (turn.J_SIDE, 2, 1, o.LEFT, 0, 1))
    main = LMain(PX, PY, PZ, o.ALT_FRONT, flags, True)
    ctx = FakeContext(touching=(PX, NX, PY, NY, PZ, NZ))
    assert main.on_question(ctx, NZ, o.JUNCTION, word) is None
    assert ctx.asked == [(PZ, o.JUNCTION, word), across]
    main.on_reply(ctx, NY, o.JUNCTION, (1,))
    assert main.on_question(ctx, NZ, o.JUNCTION, word) is None  # the level above: still out
    main.on_reply(ctx, PZ, o.JUNCTION, (0, 6, 1))  # a free module above: not yet
    ctx.asked.clear()
    assert main.on_question(ctx, NZ, o.JUNCTION, word) is None
    assert ctx.asked == [(PZ, o.JUNCTION, word)]  # asked again; across answered already
    main.on_reply(ctx, PZ, o.JUNCTION, (1,))
    assert main.on_question(ctx, NZ, o.JUNCTION, word) == (1,)
    assert main.pending == (1, o.LEFT) and main.phase == 0  # nothing committed
    # A no across first: it waits for the level above, then says no.
    main = LMain(PX, PY, PZ, o.ALT_FRONT, flags, True)
    ctx = FakeContext(touching=(PX, NX, PY, NY, PZ, NZ))
    main.on_question(ctx, NZ, o.JUNCTION, word)
    main.on_reply(ctx, NY, o.JUNCTION, (0,))
    assert main.on_question(ctx, NZ, o.JUNCTION, word) is None
    main.on_reply(ctx, PZ, o.JUNCTION, (1,))
    assert main.on_question(ctx, NZ, o.JUNCTION, word) == (0,) and main.phase == 0
