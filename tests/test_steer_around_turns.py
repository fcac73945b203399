"""Requests around turns of stacked tunnels (issue 7; docs/turns.md "Reversing stacked tunnels",
"A second turn of two by two tunnels", "Requests after a turn of three stacked tunnels").

A front skew of 2 just after a reversal of stacked tunnels: the bottom level's alt-frontend,
reversed, was made a clear backend at once, so its L-children were clear too and the backend
just ahead of it (the old true-frontend, reversed) freed its L-child-1 at once; an empty
L-child-1 place reads as "nobody above", so the L-group came apart without waiting for the
level above, which, not yet reversed, still had the word that its column below was complete and
built one more L-group ahead: two slices past the bottom's back.  An alt-frontend reversed is
now a backend clear behind (nothing stands beyond it, Proposition 13) whose L-children stay
backend until it has heard from the L-groups above and to its right (top-down, as for any
backend).  With it, a second turn of two by two tunnels and any request after a turn of three
stacked are built (run clean: the sweeps in docs/turns.md).

Whole runs of the routes sweep's families (``runs/steering.py route_plan``) in every execution
model, with and without message loss, every move checked by the authority and the monitors, the
traces by ``robomotion trace verify``; and the rule one message at a time.
"""

from __future__ import annotations

import asyncio

import pytest
from matrix import DROP_IDS, DROPS
from test_roles import FakeContext

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NY, NZ, PX, PY, PZ
from robomotion_actors.roles import LMain
from robomotion_actors.roles import lmain as lm
from robomotion_actors.roles import orders as o
from robomotion_actors.roles import turn as turn_roles
from robomotion_actors.roles.lchild import LChild1
from robomotion_actors.runs.builders import cube
from robomotion_actors.runs.scenario import Scenario
from robomotion_actors.runs.sim import Simulation
from robomotion_actors.runs.steering import reversal_hold, route_plan
from robomotion_actors.transport import Faults

MODELS, IDS = DROPS, DROP_IDS
TURNS = ["turn-left", "turn-right"]


def route(
    family: str, sides, model: str, drop: float, turn: str, tmp_path, seed: int = 1, sims=None
):
    """One run of the routes sweep's ``family`` (its legs and requests, ``route_plan``), with a
    trace: asserts it clean (every leg done, every request acknowledged, no violation, no
    deadlock, front skew at most 1, the trace verifies, and a route ending with a reversal back
    in at most 1.5 times the steps of the leg before); its metrics (the simulation appended to
    ``sims`` if given)."""
    legs, requests, back = route_plan(family, turn)
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": list(sides)},
            "run": {"model": model, "seed": seed, "max_steps": 3000},
            "faults": {"drop": drop},
            "route": [{"direction": d, "length": n} for d, n in legs],
            "control": [{"request": r, "at_distance": at} for r, at in requests],
        }
    )
    trace = tmp_path / "route.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    if sims is not None:
        sims.append(sim)
    m = asyncio.run(sim.run()).metrics
    assert m["violations"] == 0 and not m["deadlock"], m["violations"]
    assert m["front_skew"] <= 1
    done = [leg["done_at"] for leg in m["route"]]
    assert None not in done, m["route"]
    assert all(c["acknowledged"] is not None for c in m["control"]), m["control"]
    if back:
        assert done[-1] - done[-2] <= 1.5 * (done[-2] - done[-3]), done
    summary = verify_trace(trace)
    assert summary["ok"] and summary["complete"] and summary["metrics_mismatch"] == [], summary
    return m


# The runs that had a front skew of 2 (docs/turns.md): family, box, seed, model, drop, turn.
SKEWED = [
    ("turn-after-reversal", (8, 2, 4), 2, "serial", 0.3, "turn-left"),
    ("reverse-after-turn", (8, 4, 4), 11, "asynchronous", 0.3, "turn-left"),
    ("reverse-after-turn", (8, 4, 4), 19, "asynchronous", 0.3, "turn-right"),
    ("turn-after-reversal", (8, 4, 4), 18, "synchronous", 0.3, "turn-left"),
    ("u", (8, 4, 4), 5, "serial", 0.3, "turn-left"),
]


@pytest.mark.parametrize(
    ("family", "sides", "seed", "model", "drop", "turn"),
    SKEWED,
    ids=[f"{f}-{'x'.join(map(str, b))}-seed-{s}" for f, b, s, *_ in SKEWED],
)
def test_the_runs_that_had_a_front_skew_of_2_keep_it_at_1(
    family, sides, seed, model, drop, turn, tmp_path
):
    """Each of them clean (above), its front skew at most 1 at every step."""
    route(family, sides, model, drop, turn, tmp_path, seed=seed)


@pytest.mark.parametrize("turn", TURNS, ids=["left", "right"])
@pytest.mark.parametrize("family", ["u", "s"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_two_by_two_tunnels_turn_a_second_time(family, model, drop, turn, tmp_path):
    """Box 8 x 4 x 4: +x 3, the turn after 2 units, 5 along the new axis, a second turn the same
    way (a U) or the other way (an S) after 6, 4 along the third axis, reversed, 4 back: clean."""
    m = route(family, (8, 4, 4), model, drop, turn, tmp_path)
    assert [c["request"] for c in m["control"]] == [
        turn,
        turn if family == "u" else ("turn-left" if turn == "turn-right" else "turn-right"),
        "reverse",
    ]


STACKED3 = ["reverse-after-turn", "turn-after-reversal", "u", "s", "turn-reverse-turn"]


@pytest.mark.parametrize("turn", TURNS, ids=["left", "right"])
@pytest.mark.parametrize("family", STACKED3)
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_three_stacked_tunnels_take_requests_around_a_turn(family, model, drop, turn, tmp_path):
    """Box 8 x 2 x 6: a reversal after the turn, a turn after a reversal (then reversed again),
    a second turn (U and S, then reversed), and a turn, a reversal and a turn: clean."""
    route(family, (8, 2, 6), model, drop, turn, tmp_path)


@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_stacked_tunnels_reversed_at_the_front_hand_over_stay_aligned(model, drop):
    """Plain reversals (no turn) of a cube of side 8 (four levels) at steps around front
    hand-overs: no violation, no deadlock, front skew at most 1."""
    for at in (31, 52):
        sim = Simulation(
            cube(8),
            model=model,
            seed=2,
            goal=None,
            max_steps=at + 60,
            faults=Faults(drop=drop),
            control=[("reverse", at, None)],
            watchdog=150,
        )
        m = asyncio.run(sim.run()).metrics
        assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1, (at, m)


def test_a_reversed_alt_frontend_waits_for_the_level_above_before_it_comes_apart():
    """An alt-frontend (complete, a level above it) acts on REVERSE-DIRECTION: a backend clear
    behind (no checks behind it: nothing stands beyond it), its L-children told BACKEND, not
    BACKEND_CLEAR (the backend ahead cannot free them), and it asks the L-group above DIS-READY
    and nothing more until that answers; then it is BACKEND_CLEAR, tells its L-children so, and
    hands the backend status on once they have answered."""
    main = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(o.HAS_ABOVE), initialized=True)
    ctx = FakeContext(touching=(PY, PZ, NX))
    main.on_tell(ctx, o.CONTROLLER_FACE, o.REVERSE_DIRECTION, (1,))
    assert (main.rev, main.fwd, main.status, main.phase) == (1, NX, o.BACKEND, lm.B_CLEAR)
    inits = [b for f, k, b in ctx.asked if k == o.INIT_LCHILD]
    assert sorted(b[:2] for b in inits) == [(o.LCHILD1, o.BACKEND), (o.LCHILD2, o.BACKEND)]
    child1 = LChild1(o.BACKEND, NX, PY, PZ, 1)
    order = o.order(o.FORWARD, NX, PY, PZ, 0, 1)
    assert child1.on_question(FakeContext(touching=(NX,)), NX, o.MOVE_DIRECTION, order) is None
    for face in (PZ, PY):
        main.on_reply(ctx, face, o.INIT_LCHILD, ())
    for _ in range(3):
        main.on_tick(ctx)
    assert {(f, b) for f, k, b in ctx.asked if k == o.DIS_READY} == {(PZ, (1,))}
    assert main.phase == lm.B_CLEAR and not any(k == o.BECOME_BACKEND for _, k, _ in ctx.asked)
    main.on_reply(ctx, PZ, o.DIS_READY, (1,))
    ctx.asked.clear()
    main.on_tick(ctx)
    assert main.status == o.BACKEND_CLEAR and main.phase == lm.B_TELL
    inits = [b for f, k, b in ctx.asked if k == o.INIT_LCHILD]
    assert sorted(b[:2] for b in inits) == [
        (o.LCHILD1, o.BACKEND_CLEAR),
        (o.LCHILD2, o.BACKEND_CLEAR),
    ]
    for face in (PZ, PY):
        main.on_reply(ctx, face, o.INIT_LCHILD, ())
    main.on_tick(ctx)
    assert [(f, b) for f, k, b in ctx.asked if k == o.BECOME_BACKEND] == [(NX, (1,))]
    assert main.phase == lm.B_HANDOVER


def test_a_reversal_asked_during_a_turn_is_held_until_the_junction_is_gone():
    """A reversal asked with a turn (sent once the turn is acknowledged) is acted on only once the
    old section has come round the corner, tens of steps later (``runs/steering.py --hold``
    measures it), and acknowledged then; the run clean."""
    r = reversal_hold((8, 2, 2), model="serial", seed=1, turn="turn-left")
    assert r["violations"] == 0 and not r["deadlock"]
    assert r["turn_acknowledged"] is not None and r["reverse_sent"] >= r["turn_acknowledged"]
    assert r["held"] is not None and r["held"] > 20, r
    assert r["acknowledged"] is not None and r["acknowledged"] >= r["held"], r


def test_a_backend_made_by_a_reversal_tells_an_l_main_behind_it_the_reversal():
    """An L-main made behind a true-frontend by a late copy of its INIT-LMAIN (after the
    true-frontend reversed, and told the reversal to the module there while it was still free)
    would stay an alt-frontend of the old direction behind the new backend, which waits for the
    space behind it to clear: a deadlock (soak seed 7, run 940).  The backend, as it starts the
    check of the space behind itself, asks the module there REVERSE-DIRECTION once, and that
    L-main acts on the reversal it missed."""
    main = LMain(PX, PY, PZ, o.TRUE_FRONT, o.initial_flags(0), initialized=True)
    ctx = FakeContext(touching=(PY, PZ, PX))
    main.on_tell(ctx, o.CONTROLLER_FACE, o.REVERSE_DIRECTION, (1,))
    assert main.status == o.BACKEND and main.fwd == NX and main.flags & o.RECHECK
    for face in (PZ, PY):
        main.on_reply(ctx, face, o.INIT_LCHILD, ())
    main.phase = lm.B_CHECK_CHILD2
    ctx.asked.clear()
    main.on_reply(ctx, PY, o.READY_TO_DIS, (1,))  # clear behind its L-child-2
    assert main.phase == lm.B_CHECK_SELF and ctx.asked == [(PX, o.REVERSE_DIRECTION, (1,))]
    ctx.asked.clear()
    main.on_tick(ctx)  # once: a backend checking behind itself asks nobody else
    assert not any(k == o.REVERSE_DIRECTION for _, k, _ in ctx.asked)
    stale = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(0), rev=0)
    assert stale.on_question(FakeContext(touching=(NX,)), NX, o.REVERSE_DIRECTION, (1,)) == ()
    assert (stale.rev, stale.fwd, stale.status) == (1, NX, o.BACKEND)


# Up to four by four tunnels, one reversal after the turn (sweep: --routes reverse-after-turn
# --boxes 8x6x2,8x2x8,8x6x4,8x8x2,8x4x6,8x8x4,8x8x8 --seeds 5, 420 runs clean).
GRID_REVERSED = [
    ((8, 6, 4), "serial", 0.3),
    ((8, 6, 4), "synchronous", 0.3),
    ((8, 6, 4), "asynchronous", 0.3),
    ((8, 8, 8), "serial", 0.0),
    ((8, 8, 8), "synchronous", 0.3),
    ((8, 8, 8), "asynchronous", 0.3),
]


@pytest.mark.slow
@pytest.mark.parametrize("turn", TURNS, ids=["left", "right"])
@pytest.mark.parametrize(
    ("sides", "model", "drop"),
    GRID_REVERSED,
    ids=[f"{'x'.join(map(str, b))}-{m}-drop-{d}" for b, m, d in GRID_REVERSED],
)
def test_a_grid_of_tunnels_reverses_after_its_turn(sides, model, drop, turn, tmp_path):
    """Box 8 x 6 x 4 and the cube of side 8 (four by four tunnels): +x 3, the turn after 2
    units, 4 along the new axis, reversed after 7 units in all, 4 back along it: clean, the way
    back in at most 1.5 times the steps of the way out (``route``)."""
    m = route("reverse-after-turn", sides, model, drop, turn, tmp_path)
    assert [c["request"] for c in m["control"]] == [turn, "reverse"]


# -- any request around the turn of any robot that turns (issue 7; docs/turns.md "Requests
# around the turns of the larger robots") --------------------------------------------------------


# Each family's requests: (reversals, turns).
COUNTS = {
    "reverse-after-turn": (1, 1),
    "turn-reverse-reverse": (2, 1),
    "u": (1, 2),
    "s": (1, 2),
    "turn-after-reversal": (2, 1),
    "turn-reverse-turn": (1, 2),
}


def acted_once(sim, family: str) -> None:
    """Every L-main of the robot acted on each request of ``family`` once (a route that ends
    with a turn: the L-mains of that turn's old section, not yet come round, have not)."""
    mains = [x.role for x in sim.runtime.modules if isinstance(x.role, LMain)]
    reversals, turns = COUNTS[family]
    if route_plan(family, "turn-left")[2]:
        assert mains and {(r.rev, r.turn) for r in mains} == {(reversals, turns)}
    else:
        assert mains and {(r.rev, r.turn) for r in mains} <= {
            (reversals, turns - 1),
            (reversals, turns),
        }
        assert any(r.turn == turns for r in mains)


@pytest.mark.parametrize("turn", TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_five_tunnels_side_by_side_reverse_after_their_turn(model, drop, turn, tmp_path):
    """Box 8 x 10 x 2 (five lanes: the reversal was refused beyond four by four): +x 3, the turn
    after 2 units, 4 along the new axis, reversed, 4 back: clean (``route``), every L-main
    reversed once and turned once."""
    sims: list = []
    route("reverse-after-turn", (8, 10, 2), model, drop, turn, tmp_path, sims=sims)
    acted_once(sims[0], "reverse-after-turn")


@pytest.mark.parametrize("turn", TURNS, ids=["left", "right"])
@pytest.mark.parametrize("family", ["u", "s", "turn-after-reversal"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_three_tunnels_side_by_side_turn_again_and_turn_after_a_reversal(
    family, model, drop, turn, tmp_path
):
    """Box 8 x 6 x 2 (three lanes: refused after a turn but one reversal): a second turn the
    same way (U) and the other way (S), each then reversed; and reversed, turned, reversed
    again: clean."""
    sims: list = []
    route(family, (8, 6, 2), model, drop, turn, tmp_path, sims=sims)
    acted_once(sims[0], family)


@pytest.mark.slow
@pytest.mark.parametrize("turn", TURNS, ids=["left", "right"])
@pytest.mark.parametrize("family", ["turn-reverse-reverse", "turn-reverse-turn"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_a_grid_of_tunnels_reverses_twice_or_turns_again_after_its_turn(
    family, model, drop, turn, tmp_path
):
    """Box 8 x 6 x 4 (three by two tunnels): the turn, reversed, reversed again (the last leg
    back along the new axis in time); the turn, reversed, a left turn: clean."""
    sims: list = []
    route(family, (8, 6, 4), model, drop, turn, tmp_path, sims=sims)
    acted_once(sims[0], family)


@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_four_tunnels_side_by_side_turn_right_reverse_and_turn_left(model, drop, tmp_path):
    """Box 8 x 8 x 2: a right turn, reversed (facing the new axis back, the L-children-2 at the
    old forward), then a left turn, toward the old backward: the prep across reaches the
    innermost lane's first junction row (a right turn's ``R0``, ``RightG``), which once its old
    section was gone still dropped every JUNCTION answer, so the prep waited for ever and the
    second turn never came (every seed, every model): clean."""
    sims: list = []
    route("turn-reverse-turn", (8, 8, 2), model, drop, "turn-right", tmp_path, sims=sims)
    acted_once(sims[0], "turn-reverse-turn")


def test_a_right_turns_first_row_answers_a_later_turns_prep_once_its_old_section_is_gone():
    """``RightG`` (a right turn's ``R0``) drops the JUNCTION answers of its own junction while
    the old section is still behind it; once it is gone, an answer to a J_GPREP it passed on
    ahead along its tunnel is taken (the prep's state: 1 asked, 2 yes)."""
    front = LMain(PX, PY, PZ, o.TRUE_FRONT, o.initial_flags(0), initialized=True)
    for gstat, state in ((o.MIDDLE, 1), (-1, 2)):
        r = turn_roles.RightG(front, NY, 1, o.RIGHT)
        r.gstat = gstat
        turn_roles._set_bits(r, turn_roles._GPA, 1)
        r.on_reply(FakeContext(touching=(NY, PX, PZ)), r.fwd, o.JUNCTION, (1,))
        assert turn_roles._side_state(r, turn_roles._GPA) == state


def test_a_back_clear_answer_from_before_a_reversal_is_not_taken_by_the_next_check():
    """An L-child-1 of a backend asks its path module BACK-CLEAR; the answer (clear) comes, but
    before the check asks again the L-group reverses (a frontend), and much later, reversed
    again, is a backend once more.  Its next check asks the path module again: the answer kept
    from before was taken at once, with a module then behind the path space (on its way in from
    behind this L-child), which was left cut off (box 8 x 8 x 8, reversed, turned right,
    reversed, asynchronous, drop 0.3, seed 1: 1030 violations).  A module arriving behind it
    likewise makes it ask again."""
    child = LChild1(o.BACKEND, PX, PY, PZ, 0)
    ctx = FakeContext(touching=(PY,))  # its path module there, nobody behind
    assert child.on_question(ctx, NZ, o.READY_TO_DIS, (1,)) is None
    assert ctx.asked == [(PY, o.BACK_CLEAR, (PX,))]
    child.on_reply(ctx, PY, o.BACK_CLEAR, (1,))
    for status, fwd, rev in ((o.TRUE_FRONT, NX, 1), (o.BACKEND, PX, 2)):
        child.on_question(ctx, NZ, o.INIT_LCHILD, (o.LCHILD1, status, fwd, PY, PZ, rev))
        child.on_tick(ctx)
    ctx = FakeContext(touching=(PY,))
    assert child.on_question(ctx, NZ, o.READY_TO_DIS, (1,)) is None
    assert ctx.asked == [(PY, o.BACK_CLEAR, (PX,))]
    child.on_reply(ctx, PY, o.BACK_CLEAR, (1,))
    child.on_tick(FakeContext(touching=(PY, NX), changed=(NX,)))  # somebody came behind it
    ctx = FakeContext(touching=(PY,))  # and went on, behind the path space
    assert child.on_question(ctx, NZ, o.READY_TO_DIS, (1,)) is None
    assert ctx.asked == [(PY, o.BACK_CLEAR, (PX,))]


@pytest.mark.parametrize("status", [o.BACKEND, o.BACKEND_CLEAR], ids=["backend", "clear"])
def test_a_backend_asked_a_prep_across_passes_it_on_to_its_front(status):
    """A J_GPREP across reaches an inner lane at the decider's slice; in a short robot that
    L-group can be the lane's backend (the inner lanes of a right turn run ahead, their backs
    too).  It said no, the decider passed slice after slice, and a right turn of box 4 x 8 x 4
    stopped (serial, drop 0.3, seed 1).  A backend passes the prep on ahead, as a middle L-group
    does, and gives its front's answer."""
    m = LMain(PX, PY, PZ, status, o.HAS_LEFT, initialized=True)
    ctx = FakeContext(touching=(PX, NY))
    prep = (turn_roles.J_GPREP, 8, 1, o.RIGHT, 0)
    assert m.on_question(ctx, NY, o.JUNCTION, prep) is None
    assert ctx.asked == [(PX, o.JUNCTION, (turn_roles.J_GPREP, 7, 1, o.RIGHT, 0))]
    m.on_reply(ctx, PX, o.JUNCTION, (1,))
    assert m.on_question(ctx, NY, o.JUNCTION, prep) == (1,)


def test_a_middle_lane_asked_a_prep_across_asks_along_and_across_at_once():
    """J_GPREP from the lane outside it to a middle L-main of a lane with another inside it: it
    asks the lane inside it (J_GPREP, ``k + 2``) and its own tunnel ahead (``k - 1``) in the
    same turn, and answers once both have: yes on two yeses; a no across while the answer
    ahead is still out waits for it, then is a no.  One after the other (the answer across
    first), the preps of six side by side took over 200 steps with no move (box 8 x 12 x 4, a
    right turn then a left one, synchronous, drop 0.3, seed 1: the watchdog's deadlock)."""
    flags = o.HAS_LEFT | o.HAS_RIGHT
    prep = (turn_roles.J_GPREP, 4, 2, o.RIGHT, 0)
    across = (PY, o.JUNCTION, (turn_roles.J_GPREP, 6, 2, o.RIGHT, 0))
    along = (PX, o.JUNCTION, (turn_roles.J_GPREP, 3, 2, o.RIGHT, 0))
    for first, second, answer in (((1,), (1,), (1,)), ((0,), (1,), (0,)), ((1,), (0,), (0,))):
        m = LMain(PX, PY, PZ, o.MIDDLE, flags, initialized=True)
        m.turns = 1  # one turn done: this request is the second
        ctx = FakeContext(touching=(PX, NX, PY, NY))
        assert m.on_question(ctx, NY, o.JUNCTION, prep) is None
        assert sorted(ctx.asked) == sorted([across, along])
        m.on_reply(ctx, PY, o.JUNCTION, first)  # across
        assert m.on_question(ctx, NY, o.JUNCTION, prep) is None  # ahead: still out
        m.on_reply(ctx, PX, o.JUNCTION, second)  # along
        assert m.on_question(ctx, NY, o.JUNCTION, prep) == answer
    # A no ahead is a no at once, the question across given up: after a turn the lane inside
    # may have no L-group at this slice (asynchronous, drop 0.3, seed 2, box 8 x 12 x 4, S).
    m = LMain(PX, PY, PZ, o.MIDDLE, flags, initialized=True)
    m.turns = 1
    ctx = FakeContext(touching=(PX, NX, PY, NY))
    assert m.on_question(ctx, NY, o.JUNCTION, prep) is None
    m.on_reply(ctx, PX, o.JUNCTION, (0,))
    assert m.on_question(ctx, NY, o.JUNCTION, prep) == (0,)
    assert ctx.cancelled == [(PY, o.JUNCTION)] and not ctx.asking(PY, o.JUNCTION)


def test_the_prep_of_a_slice_passed_is_answered_no_by_an_l_main_asked_a_later_one():
    """Two preps along one lane: the decider's at a slice it has since passed (still asked: the
    lanes' L-mains between repeat their questions), and the one of the slice after, which asks
    each L-main a count one larger.  An L-main that has passed the later one on ahead answers the
    earlier no at once: taking turns at its one state (and at those ahead), neither was answered
    (box 8 x 12 x 4, a right turn then a left one, synchronous, drop 0.3, seed 2)."""
    m = LMain(PX, PY, PZ, o.MIDDLE, o.HAS_LEFT, initialized=True)
    m.turns = 1
    ctx = FakeContext(touching=(PX, NX, NY))
    later = (turn_roles.J_GPREP, 9, 2, o.RIGHT, 0)
    earlier = (turn_roles.J_GPREP, 8, 2, o.RIGHT, 0)
    assert m.on_question(ctx, NX, o.JUNCTION, later) is None
    assert ctx.asked == [(PX, o.JUNCTION, (turn_roles.J_GPREP, 8, 2, o.RIGHT, 0))]
    assert m.on_question(ctx, NX, o.JUNCTION, earlier) == (0,)
    assert len(ctx.asked) == 1  # the later one's question ahead stays
    m.on_reply(ctx, PX, o.JUNCTION, (1,))
    assert m.on_question(ctx, NX, o.JUNCTION, later) == (1,)


@pytest.mark.parametrize("turn", TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_six_tunnels_side_by_side_turn_twice_in_an_s(model, drop, turn, tmp_path):
    """Box 8 x 12 x 2 (six lanes: any request around the turn was refused beyond five by five,
    but one reversal after it): a turn, 5 along the new axis, a turn the other way, 4 on,
    reversed, 4 back.  After the first turn the lanes' ends lie rows apart, so the second turn's
    prep across goes a long way along each lane (asked along and across at once now): clean,
    every L-main having acted on each request once."""
    sims: list = []
    route("s", (8, 12, 2), model, drop, turn, tmp_path, sims=sims)
    acted_once(sims[0], "s")
