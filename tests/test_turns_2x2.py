"""CHANGE-DIRECTION of two by two tunnels (box a x 4 x 4; roles/turn.py, docs/turns.md "Two by
two tunnels"): the bottom tunnel furthest toward the new direction decides.  It asks everyone
first, committing nobody (J_LPREP to the level above, which asks the inner upper tunnel with a
J_SIDE prep), then tells the inner bottom tunnel (J_SIDE), and only on its yes the level above
(J_LEVEL), which tells the inner upper one (J_SIDE): both outer tunnels turn at the slice of the
decider, both inner ones 2 slices on, and the four new sections run on as a robot two by two.

Whole runs in every execution model, with and without message loss and with every fault, every
move checked by the authority and the monitors and the trace by ``robomotion trace verify``; and
the new rules one message at a time.
"""

from __future__ import annotations

import asyncio

import pytest
from matrix import FAULT_IDS, FAULTS, LEFT_RIGHT, MORE_FAULT_IDS, MORE_FAULTS
from test_roles import FakeContext

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NY, NZ, PX, PY, PZ, unpack
from robomotion_actors.roles import Free, LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.builders import box
from robomotion_actors.runs.controller import ControlError, Controller, TunnelOf
from robomotion_actors.runs.scenario import Scenario
from robomotion_actors.transport import Faults

MODELS, IDS = FAULTS + MORE_FAULTS, FAULT_IDS + MORE_FAULT_IDS
TURNS = LEFT_RIGHT
JUNCTION_MAINS = (turn.Headless, turn.JunctionG, turn.RightG)


def square_route(model: str, faults: dict, tmp_path, request: str, leg: str):
    """A box 8 x 4 x 4 on an L-shaped route (+x 3, then 8 along the new axis, the turn asked
    after 2 units).  Also: each module's tunnel of the start layout ``(lane, level)`` (lane 0 at
    y in {0, 1}), and the slice at which each tunnel turned, read from its junction's L-mains:
    the deciding ``Y`` (Headless) stands at it, ``R0`` (JunctionG, RightG) one slice behind."""
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 4, 4]},
            "run": {"model": model, "seed": 1, "max_steps": 2000},
            "faults": faults,
            "route": [{"direction": "+x", "length": 3}, {"direction": leg, "length": 8}],
            "control": [{"request": request, "at_distance": 2}],
        }
    )
    trace = tmp_path / "square.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    start = [(unpack(p)[1] // 2, unpack(p)[2] // 2) for p in sim.world.pos]
    turned_at: dict[tuple, set] = {}

    def watch() -> bool:
        for m in sim.runtime.modules:
            role = m.role
            if isinstance(role, JUNCTION_MAINS):
                x = unpack(sim.world.pos[m.id])[0]
                turned_at.setdefault(start[m.id], set()).add(
                    x if isinstance(role, turn.Headless) else x + 1
                )
        return False

    outcome = asyncio.run(sim.run(should_stop=watch))
    return sim, outcome, verify_trace(trace), start, turned_at


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_two_by_two_tunnels_turn_and_travel_on_aligned(model, faults, kind, leg, tmp_path):
    """+x 3, then 8 units along the new axis: both legs done, the request acknowledged, no
    violation, no deadlock, front skew at most 1, the trace verifies.  Both outer tunnels (left:
    y 2..3; right: y 0..1) turn at the same slice ``d``, both inner ones at ``d + 2``; afterwards
    the old sections are gone and the four tunnels aligned in the new frame: every module of a
    tunnel in its own cross-section (x in {d-1, d} for the outer lane, {d+1, d+2} for the inner
    one; z in its own level's two layers), all on the new side of the old tunnels, and the ends
    of the four along the new axis at most two rows apart (each at most one from a neighbour's:
    measured, serial, drop 0.3, left: the backs at y 4, 5, 5, 6)."""
    sim, outcome, summary, start, turned_at = square_route(model, faults, tmp_path, kind, leg)
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]
    assert m["control"][0]["acknowledged"] is not None
    assert summary["ok"] and summary["complete"], summary
    outer, inner = (1, 0) if kind == "turn-left" else (0, 1)
    [d] = turned_at[(outer, 0)]
    for tunnel, slices in turned_at.items():
        assert slices == {d if tunnel[0] == outer else d + 2}, (tunnel, slices)
    assert len(turned_at) == 4, turned_at
    cells = [unpack(c) for c in sim.world.pos]
    for mid, (x, y, z) in enumerate(cells):
        lane, level = start[mid]
        columns = (d - 1, d) if lane == outer else (d + 1, d + 2)
        assert x in columns and z in (2 * level, 2 * level + 1), (mid, (x, y, z))
        assert y >= 2 if kind == "turn-left" else y <= 1, (mid, (x, y, z))
    ys = {t: [c[1] for mid, c in enumerate(cells) if start[mid] == t] for t in turned_at}
    for end in (min, max):
        ends = [end(v) for v in ys.values()]
        assert max(ends) - min(ends) <= 2, ys


def test_an_unsteered_robot_two_by_two_runs_without_a_junction_or_a_prep():
    """Without a turn request no module takes a junction role and no L-main carries a prep's
    tentative countdown; the box goes along +x."""
    from robomotion_actors.runs.sim import Simulation

    sim = Simulation(box(8, 4, 4), seed=1, goal=3, max_steps=400, faults=Faults())
    outcome = asyncio.run(sim.run())
    assert outcome.metrics["distance"] >= 3 and outcome.violations == []
    assert all(type(m.role).__module__ != turn.__name__ for m in sim.runtime.modules)
    mains = [m.role for m in sim.runtime.modules if isinstance(m.role, LMain)]
    assert all(turn.tent_k(r) < 0 and turn.side_k(r) < 0 for r in mains)


def test_turns_of_a_box_two_by_two_are_accepted_and_wider_ones_refused():
    """The scenario and the controller take a turn of a box a x 4 x 4 and of a x 4 x 14 (any
    number stacked: tests/test_turns_grid.py), not of a x 258 x 4 (129 side by side: the roles
    count lane ``k``'s prep in eight bits)."""
    ok = {"world": {"shape": "box", "sides": [8, 4, 4]}}
    Scenario.from_dict({**ok, "control": [{"request": "turn-left", "at": 3}]})
    with pytest.raises(ValueError, match="up to 128 tunnels side by side"):
        Scenario.from_dict(
            {
                "world": {"shape": "box", "sides": [8, 258, 4]},
                "control": [{"request": "turn-right", "at": 3}],
            }
        )
    from robomotion_actors.runs.sim import Simulation

    for sides, fine in (((8, 4, 4), True), ((8, 4, 14), True), ((4, 258, 4), False)):
        sim = Simulation(box(*sides), seed=1, goal=None, max_steps=1, faults=Faults())
        tunnels = sorted({(unpack(p)[1] // 2, unpack(p)[2] // 2) for p in sim.world.pos})
        ctl = Controller(sim.runtime, tunnels, tunnel_of=TunnelOf(sim.world.pos))
        if fine:
            ctl.check("turn-left")
        else:
            with pytest.raises(ControlError, match="up to 128 tunnels side by side"):
                ctl.check("turn-left")


# -- the rules, one message at a time (left turn: the outer lane B at y 2..3 has HAS_LEFT, the
# inner one A at y 0..1 HAS_RIGHT; facing +x with +z up, left is +y) -----------------------------


def alt_front(flags: int, pending: bool = True) -> LMain:
    main = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(flags), initialized=True)
    if pending:
        main.pending = (1, o.LEFT)
    return main


def junction_asks(ctx) -> list:
    return [(f, b) for f, k, b in ctx.asked if k == o.JUNCTION]


def stops(ctx) -> list:
    return [b for f, k, b in ctx.asked if k == o.STOP_BEING_FRONTEND]


def test_the_decider_asks_the_level_above_first_and_a_no_commits_nobody():
    """The bottom outer alt-frontend, complete with the turn pending, first asks the level above
    (J_LPREP) and nothing else; a no: it takes the front without the turn, having told the inner
    tunnel nothing (no J_SIDE, no J_LEVEL)."""
    y = alt_front(o.HAS_LEFT | o.HAS_ABOVE)
    ctx = FakeContext(touching=(PX, NX, PY, NY, PZ))
    y.on_tick(ctx)
    assert junction_asks(ctx) == [(PZ, (turn.J_LPREP, 1, o.LEFT, 0))] and not stops(ctx)
    y.on_reply(ctx, PZ, o.JUNCTION, (0,))
    ctx.asked.clear()
    y.on_tick(ctx)
    assert stops(ctx) == [(0,)] and junction_asks(ctx) == []


def test_the_decider_commits_the_inner_tunnel_then_the_level_above_then_turns():
    """On the level above's yes: J_SIDE (countdown 2) to the inner tunnel; on its yes J_LEVEL to
    the level above; then STOP-BEING-FRONTEND with the turn.  A J_SIDE no (the inner tunnel has
    passed its slice, and changed nothing): the front taken without the turn, no J_LEVEL (the
    level above, which held, passes too when the word below says this one has)."""
    for side_answer, stop in (((1,), (1, o.LEFT, 0)), ((0,), (0,))):
        y = alt_front(o.HAS_LEFT | o.HAS_ABOVE)
        ctx = FakeContext(touching=(PX, NX, PY, NY, PZ))
        y.on_tick(ctx)
        y.on_reply(ctx, PZ, o.JUNCTION, (1,))
        ctx.asked.clear()
        y.on_tick(ctx)
        assert junction_asks(ctx) == [(NY, (turn.J_SIDE, 2, 1, o.LEFT, 0))] and not stops(ctx)
        y.on_reply(ctx, NY, o.JUNCTION, side_answer)
        ctx.asked.clear()
        y.on_tick(ctx)
        if side_answer == (0,):
            assert stops(ctx) == [stop] and junction_asks(ctx) == []
            continue
        assert junction_asks(ctx) == [(PZ, (turn.J_LEVEL, 1, o.LEFT, 0))] and not stops(ctx)
        y.on_reply(ctx, PZ, o.JUNCTION, (1,))
        ctx.asked.clear()
        y.on_tick(ctx)
        assert stops(ctx) == [stop]
        assert turn.square_committed(y)  # it turns even with the inner section's module ahead


def test_the_level_above_answers_the_prep_after_the_inner_tunnel_beside_it_and_holds():
    """J_LPREP to the outer upper alt-frontend: it takes the turn as pending, asks the inner
    upper tunnel a J_SIDE prep, and answers only with that answer; it has agreed to nothing (it
    waits for the word below as before).  The J_LEVEL that follows commits it: before it takes
    the front it tells the inner upper tunnel its countdown (J_SIDE) and waits for the answer.
    One that has asked to take the front already says no."""
    top = alt_front(o.HAS_LEFT | o.HAS_BELOW, pending=False)
    ctx = FakeContext(touching=(PX, NX, PY, NY, NZ))
    prep = (turn.J_LPREP, 1, o.LEFT, 0)
    assert top.on_question(ctx, NZ, o.JUNCTION, prep) is None
    assert (NY, o.JUNCTION, (turn.J_SIDE, 2, 1, o.LEFT, 0, 1)) in ctx.asked
    assert top.pending == (1, o.LEFT) and top.phase == 0
    top.on_reply(ctx, NY, o.JUNCTION, (1,))
    assert top.on_question(ctx, NZ, o.JUNCTION, prep) == (1,) and top.phase == 0
    assert top.on_question(ctx, NZ, o.JUNCTION, (turn.J_LEVEL, 1, o.LEFT, 0)) == (1,)
    assert top.phase == turn.T_AGREED
    ctx.asked.clear()
    top.on_tick(ctx)
    assert junction_asks(ctx) == [(NY, (turn.J_SIDE, 2, 1, o.LEFT, 0))] and not stops(ctx)
    top.on_reply(ctx, NY, o.JUNCTION, (1,))
    ctx.asked.clear()
    top.on_tick(ctx)
    assert stops(ctx) == [(1, o.LEFT, 0)]
    gone = alt_front(o.HAS_LEFT | o.HAS_BELOW, pending=False)
    gctx = FakeContext(touching=(PX, NX, PY, NY, NZ))
    gctx.ask(NX, o.STOP_BEING_FRONTEND, (0,))
    assert gone.on_question(gctx, NZ, o.JUNCTION, prep) == (0,)


def test_the_inner_upper_tunnel_holds_one_slice_before_its_turning_slice():
    """A J_SIDE prep to the inner upper alt-frontend one slice before the turning slice (k = 1):
    yes, nothing dropped, no countdown, only the tentative one; it holds: told by the word below
    that the L-group there has passed, it does not take the front (an unheld one does).  At the
    turning slice already (k = 0), or a true-frontend one slice before it (it would make the
    L-main there before told): no.  A true-frontend two slices before it hands the tentative
    countdown on in INIT-LMAIN: the L-main made one slice on holds."""
    inner = alt_front(o.HAS_RIGHT | o.HAS_BELOW, pending=False)
    ctx = FakeContext(touching=(PX, NX, PY, PZ, NZ))
    assert inner.on_question(ctx, NX, o.JUNCTION, (turn.J_SIDE, 1, 1, o.LEFT, 0, 1)) == (1,)
    assert inner.flags & o.HAS_RIGHT and turn.side_k(inner) < 0 and turn.held(inner)
    assert inner.pending == (1, o.LEFT)
    for main, holds in ((inner, True), (alt_front(o.HAS_RIGHT | o.HAS_BELOW), False)):
        main.on_reply(ctx, NZ, o.JUNCTION, (1, o.TRUE_FRONT))  # J_BELOW: passed below
        assert (main.phase == 0) is holds, main.phase
    at = alt_front(o.HAS_RIGHT | o.HAS_BELOW)
    assert at.on_question(ctx, NX, o.JUNCTION, (turn.J_SIDE, 0, 1, o.LEFT, 0, 1)) == (0,)
    front = LMain(PX, PY, PZ, o.TRUE_FRONT, o.initial_flags(o.HAS_RIGHT | o.HAS_BELOW), True)
    assert front.on_question(ctx, NX, o.JUNCTION, (turn.J_SIDE, 1, 1, o.LEFT, 0, 1)) == (0,)
    assert front.on_question(ctx, NX, o.JUNCTION, (turn.J_SIDE, 2, 1, o.LEFT, 0, 1)) == (1,)
    front.flags |= o.ASM_BELOW
    fctx = FakeContext(touching=(PX, NX, PY, PZ, NZ))
    front.on_tick(fctx)
    [body] = [b for f, k, b in fctx.asked if k == o.INIT_LMAIN]
    made = FakeContext()
    assert Free().on_question(made, NX, o.INIT_LMAIN, body) == ()
    [new] = made.became
    assert turn.held(new) and new.pending == (1, o.LEFT) and new.flags & o.HAS_RIGHT


def test_the_l_children_relay_the_prep_apart_from_the_commit():
    """The decider's L-child-1 passes J_LPREP up and, once answered, the J_LEVEL after it (not
    the prep's answer again); the L-child-2 between the upper tunnels likewise the J_SIDE prep
    and the J_SIDE after it."""
    up = turn.LChild1(o.ALT_FRONT, PX, PY, PZ)
    ctx = FakeContext(touching=(PZ, NZ))
    assert up.on_question(ctx, NZ, o.JUNCTION, (turn.J_LPREP, 1, o.LEFT, 0)) is None
    up.on_reply(ctx, PZ, o.JUNCTION, (1,))
    assert up.on_question(ctx, NZ, o.JUNCTION, (turn.J_LPREP, 1, o.LEFT, 0)) == (1,)
    ctx.asked.clear()
    assert up.on_question(ctx, NZ, o.JUNCTION, (turn.J_LEVEL, 1, o.LEFT, 0)) is None
    assert ctx.asked == [(PZ, o.JUNCTION, (turn.J_LEVEL, 1, o.LEFT, 0))]
    up.on_reply(ctx, PZ, o.JUNCTION, (0,))
    assert up.on_question(ctx, NZ, o.JUNCTION, (turn.J_LEVEL, 1, o.LEFT, 0)) == (0,)
    side = turn.LChild2(o.MIDDLE, PX, PY, PZ)
    sctx = FakeContext(touching=(PY, NY))
    prep, word = (turn.J_SIDE, 2, 1, o.LEFT, 0, 1), (turn.J_SIDE, 2, 1, o.LEFT, 0)
    assert side.on_question(sctx, PY, o.JUNCTION, prep) is None
    side.on_reply(sctx, NY, o.JUNCTION, (1,))
    assert side.on_question(sctx, PY, o.JUNCTION, prep) == (1,)
    sctx.asked.clear()
    assert side.on_question(sctx, PY, o.JUNCTION, word) is None
    assert sctx.asked == [(NY, o.JUNCTION, word)]


@pytest.mark.parametrize(
    ("model", "drop", "kind", "leg"),
    [("serial", 0.0, "turn-left", "+y"), ("asynchronous", 0.3, "turn-right", "-y")],
)
def test_a_cube_of_side_4_is_two_by_two_tunnels_and_turns(model, drop, kind, leg):
    """``world.size = 4`` is a box 4 x 4 x 4: its turns are accepted and done (+x 2, then 6
    along the new axis, the turn after 1 unit): both legs, no violation, no deadlock."""
    s = Scenario.from_dict(
        {
            "world": {"size": 4},
            "run": {"model": model, "seed": 2, "max_steps": 1500},
            "faults": {"drop": drop},
            "route": [{"direction": "+x", "length": 2}, {"direction": leg, "length": 6}],
            "control": [{"request": kind, "at_distance": 1}],
        }
    )
    m = asyncio.run(s.to_simulation().run()).metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]
