"""Requests after a turn of two tunnels side by side (box a x 4 x 2; issue 7, roles/turn.py,
docs/turns.md "Requests after a side-by-side turn"): a REVERSE-DIRECTION, and a second turn (U
and S routes), then a reversal.

After such a turn the two new sections run side by side along the new axis, the inner one's
section two rows longer at the back.  What made a reversal there fail (hundreds of violations in
every model) and what the roles do now: the controller tells the tunnels apart by the tunnel each
module was built in (the start layout's cross-sections no longer hold them); J_GONE, still on its
way to the outer junction when its tunnel reverses, goes on the way it was going; a PULLER that
reverses retires its temporary child (which would pull in the outer tunnel's modules passing beside
it); the inner junction's rows, with nobody to their left before, have the outer tunnel beside
them once reversed.  Whole runs in every execution model, with and without message loss, every
move checked by the authority and the monitors, the traces by ``robomotion trace verify``; and
the new rules one message at a time.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from matrix import DROP_IDS, DROPS
from test_roles import FakeContext

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NY, NZ, PX, PY, PZ, pack, unpack
from robomotion_actors.roles import LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.roles.lchild import LChild1
from robomotion_actors.runs.builders import box
from robomotion_actors.runs.controller import tunnel_of_cell
from robomotion_actors.runs.scenario import Scenario, load_scenario
from robomotion_actors.runs.sim import Simulation
from robomotion_actors.transport import Faults

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
MODELS, IDS = DROPS, DROP_IDS
TURNS = [("turn-left", "+y", "-y"), ("turn-right", "-y", "+y")]


def tunnel(mid: int) -> int:
    """The tunnel a module was built in (box a x 4 x 2: 4 modules an L-group, y before x)."""
    return mid // 4 % 2


def wide_run(model: str, drop: float, route: list, control: list, tmp_path, max_steps=2000):
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 4, 2]},
            "run": {"model": model, "seed": 1, "max_steps": max_steps},
            "faults": {"drop": drop},
            "route": [{"direction": d, "length": n} for d, n in route],
            "control": [{"request": r, "at_distance": at} for r, at in control],
        }
    )
    trace = tmp_path / "wide.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    return sim, asyncio.run(sim.run()), verify_trace(trace)


def assert_clean(outcome, summary) -> None:
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert None not in [leg["done_at"] for leg in m["route"]], m["route"]
    assert all(c["acknowledged"] is not None for c in m["control"]), m["control"]
    assert summary["ok"] and summary["complete"] and summary["metrics_mismatch"] == [], summary


# -- whole runs ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("kind", "leg", "back"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_after_a_side_by_side_turn_a_reversal_takes_both_tunnels_back_along_the_new_axis(
    model, drop, kind, leg, back, tmp_path
):
    """+x 3, the turn after 2 units, 4 units along the new axis, the reversal, 4 units back: every
    leg done, the way back in at most 1.5 times the steps of the way out, both requests
    acknowledged, every L-main reversed once; no violation, no deadlock, front_skew at most 1,
    the trace verifies; each tunnel in its own two columns, side by side, their fronts at most a
    row apart (the inner one's front waits for the outer one's columns)."""
    sim, outcome, summary = wide_run(
        model, drop, [("+x", 3), (leg, 4), (back, 4)], [(kind, 2), ("reverse", 7)], tmp_path
    )
    assert_clean(outcome, summary)
    done = [leg["done_at"] for leg in outcome.metrics["route"]]
    assert done[2] - done[1] <= 1.5 * (done[1] - done[0]), done
    mains = [m.role for m in sim.runtime.modules if isinstance(m.role, LMain)]
    assert {r.rev for r in mains} == {1} and {r.turn for r in mains} == {1}
    cells = [unpack(c) for c in sim.world.pos]
    columns = [{c[0] for mid, c in enumerate(cells) if tunnel(mid) == t} for t in (0, 1)]
    assert all(len(c) == 2 for c in columns) and not columns[0] & columns[1], columns
    ys = [[c[1] for mid, c in enumerate(cells) if tunnel(mid) == t] for t in (0, 1)]
    fronts = [min(y) for y in ys] if back == "-y" else [max(y) for y in ys]
    assert abs(fronts[0] - fronts[1]) <= 1, fronts


U_TURNS = [
    ("turn-left", "turn-left", ["+y", "-x", "+x"]),
    ("turn-right", "turn-right", ["-y", "-x", "+x"]),
    ("turn-left", "turn-right", ["+y", "+x", "-x"]),
    ("turn-right", "turn-left", ["-y", "+x", "-x"]),
]


@pytest.mark.parametrize(("first", "second", "legs"), U_TURNS, ids=["uL", "uR", "sLR", "sRL"])
@pytest.mark.parametrize(
    ("model", "drop"), [MODELS[0], MODELS[3], MODELS[5]], ids=[IDS[0], IDS[3], IDS[5]]
)
def test_after_a_side_by_side_turn_a_second_turn_and_a_reversal_follow_the_route(
    model, drop, first, second, legs, tmp_path
):
    """+x 3, a turn after 2 units, 5 along it, a second turn (the same way: a U; the other way:
    an S) after 6, 4 along it, a reversal, 4 back: every leg done, every request acknowledged,
    every L-main having acted on both turns and the reversal; no violation, no deadlock,
    front_skew at most 1, the trace verifies.  (In an S the first turn's inner tunnel is the
    second one's outer tunnel.)"""
    route = [("+x", 3), (legs[0], 5), (legs[1], 4), (legs[2], 4)]
    control = [(first, 2), (second, 6), ("reverse", 12)]
    sim, outcome, summary = wide_run(model, drop, route, control, tmp_path, 3000)
    assert_clean(outcome, summary)
    assert [r["count"] for r in outcome.metrics["control"]] == [1, 2, 1]
    mains = [m.role for m in sim.runtime.modules if isinstance(m.role, LMain)]
    assert {(r.turn, r.rev) for r in mains} == {(2, 1)}


def held(model: str, drop: float, kind: str, then: str, at: int, sign: int):
    """The turn at step 30, ``then`` at ``at``: the run, and the centre of mass along the first
    turn's new axis at each step."""
    ys: list[float] = []
    holder: dict = {}

    def watch(t: int, d: float) -> None:
        world = holder["sim"].world
        ys.append(sign * sum(unpack(p)[1] for p in world.pos) / world.n)

    sim = Simulation(
        box(8, 4, 2),
        model=model,
        seed=1,
        goal=None,
        max_steps=900,
        faults=Faults(drop=drop),
        control=[(kind, 30, None), (then, at, None)],
        progress=watch,
    )
    holder["sim"] = sim
    return sim, asyncio.run(sim.run()), ys


@pytest.mark.parametrize(("kind", "sign"), [("turn-left", 1), ("turn-right", -1)])
@pytest.mark.parametrize(("model", "drop"), [("serial", 0.0), ("asynchronous", 0.3)])
def test_a_reversal_or_a_second_turn_during_a_side_by_side_turn_is_held_then_acted_on(
    model, drop, kind, sign
):
    """The turn at step 30, then at step 31, 60 or 120 (the junctions just made, taking the old
    sections in, or gone) a reversal, or at 70 a second (left) turn: every request
    acknowledged, no violation, no deadlock, front_skew at most 1; reversed, every L-main faces
    back along the new axis (each reversed once) and the centre of mass has come back at least
    6 units within 900 steps; turned again, every L-main faces the second turn's way."""
    back = NY if sign > 0 else PY
    second = NX if sign > 0 else PX  # a left turn from +y is -x, from -y it is +x
    cases = [("reverse", at, back) for at in (31, 60, 120)] + [("turn-left", 70, second)]
    for then, at, fwd in cases:
        sim, outcome, ys = held(model, drop, kind, then, at, sign)
        m = outcome.metrics
        case = (then, at)
        assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1, case
        assert all(r["acknowledged"] is not None for r in m["control"]), (case, m["control"])
        mains = [x.role for x in sim.runtime.modules if isinstance(x.role, LMain)]
        assert mains and all(r.fwd == fwd for r in mains), case
        if then == "reverse":
            assert {r.rev for r in mains} == {1}, case
            assert max(ys) - ys[-1] >= 6, (case, max(ys), ys[-1])
        else:
            assert {r.turn for r in mains} == {2}, case


def test_the_wide_route_and_back_config_reaches_its_goal(tmp_path):
    """configs/wide_route_back.toml: a box 8 x 4 x 2, 8 units along +x, a left turn, 8 along +y,
    a reversal, 8 back along -y: goal reached, no violation, and the trace verifies."""
    s = load_scenario(CONFIGS / "wide_route_back.toml")
    assert [leg.direction for leg in s.route] == ["+x", "+y", "-y"]
    assert s.world.sides == [8, 4, 2]
    trace = tmp_path / "wide_route_back.jsonl"
    outcome = asyncio.run(s.to_simulation(trace_path=str(trace)).run())
    summary = verify_trace(trace)
    assert outcome.metrics["reached"]
    assert_clean(outcome, summary)


# -- the rules, one message at a time -----------------------------------------------------------


def test_after_a_side_by_side_turn_the_controller_counts_each_tunnel_by_where_it_was_built():
    """Box 8 x 4 x 2 after a turn: both new sections lie across x, so the start layout's
    cross-sections (y // 2) no longer tell them apart: acknowledgements from two modules of the
    same tunnel, standing at y 0 and y 3, are one tunnel, not both; the other tunnel's makes it
    both."""
    sim = Simulation(box(8, 4, 2), seed=1, goal=None, max_steps=10)
    controller, rt = sim.controller, sim.runtime
    rt.broadcast = lambda targets, kind, body: None
    controller.request("turn-left")
    controller.step(1)
    rt.controller_inbox = [(0, o.ACK_CHANGE_DIRECTION, (1,)), (4, o.ACK_CHANGE_DIRECTION, (1,))]
    controller.step(2)
    assert controller.done[-1].acknowledged == 2
    controller.request("reverse")
    controller.step(3)
    a, b, other = 0, 8, 4  # modules 0 and 8 built in tunnel 0, module 4 in tunnel 1
    assert tunnel(a) == tunnel(b) != tunnel(other)
    rt.world.pos[a], rt.world.pos[b] = pack(11, 0, 0), pack(11, 3, 0)
    assert tunnel_of_cell(rt.world.pos[a]) != tunnel_of_cell(rt.world.pos[b])
    rt.controller_inbox = [(a, o.ACK_REVERSE_DIRECTION, (1,)), (b, o.ACK_REVERSE_DIRECTION, (1,))]
    controller.step(4)
    assert not controller.idle  # one tunnel only
    rt.controller_inbox = [(other, o.ACK_REVERSE_DIRECTION, (1,))]
    controller.step(5)
    assert controller.idle and controller.done[-1].acknowledged == 5


def test_j_gone_goes_on_the_way_it_was_going_after_a_reversal():
    """An inner L-main of the new section (frame +y) asked J_GONE from behind passes it on ahead;
    reversed since (frame -y), asked from what is now ahead, it passes it on the same way, and
    takes the reply from there; the outer junction's R0, still in the old frame (+x), takes the
    word that comes along its fwd, sideways in the new frame, as its own."""
    m = LMain(PY, PX, PZ, o.MIDDLE, o.initial_flags(o.HAS_LEFT), initialized=True)
    ctx = FakeContext(touching=(PY, NY, PX, PZ))
    assert m.on_question(ctx, NY, o.JUNCTION, (turn.J_GONE, 1)) == ()
    assert (PY, o.JUNCTION, (turn.J_GONE, 0)) in ctx.asked
    r = LMain(NY, PX, PZ, o.MIDDLE, o.initial_flags(o.HAS_LEFT), initialized=True)
    rctx = FakeContext(touching=(PY, NY, PX, PZ))
    assert r.on_question(rctx, NY, o.JUNCTION, (turn.J_GONE, 1)) == ()
    assert (PY, o.JUNCTION, (turn.J_GONE, 0)) in rctx.asked
    turn.deciding_reply(r, rctx, PY, o.JUNCTION, ())
    assert (r.flags >> turn._GONE_K & 3) == 0  # answered: nothing more to pass on
    r0 = LMain(PX, PY, PZ, o.MIDDLE, o.initial_flags(0), initialized=True)
    g = turn.JunctionG(r0, PY, 1, o.LEFT)
    g.flags |= turn._SIDE_WAIT
    gctx = FakeContext(touching=(PX, NX, PY, PZ))
    assert g.on_question(gctx, PX, o.JUNCTION, (turn.J_GONE, 0)) == ()
    assert g.flags & turn._GONE and gctx.asked == []


def test_a_puller_that_reverses_retires_its_temporary_child():
    """A PULLER (new frame +y, old forward +x) acting on a reversal: it asks its L-child-1 place
    for an ordinary L-child-1 (no temporary child any more), directs nobody behind it in the old
    frame, and makes no temporary child of whoever comes to that place; the temporary child
    asked so becomes an ordinary L-child-1 of the reversed frame."""
    p = turn.Puller(PX, PY, PZ, 0, 1, PY, PX, o.MIDDLE)
    p.acks = 3
    p.gstat = o.BACKEND  # (a left turn's PULLER: G took the new frame, gstat stays)
    ctx = FakeContext(touching=(PY, NY, PX, PZ, NX))
    p.on_question(ctx, PY, o.REVERSE_DIRECTION, (1,))
    assert p.rev == 1 and p.fwd == NY
    inits = [b for f, k, b in ctx.asked if k == o.INIT_LCHILD and f == PZ]
    assert inits and all(b[0] == o.LCHILD1 for b in inits)
    assert not p.watched() & 1 << NX
    assert p.on_question(ctx, NX, o.BECOME_FREE, ()) is None
    child = turn.TempChild(o.MIDDLE, PY, PX, PZ, 0, NX)
    cctx = FakeContext(touching=(NX, PX))
    assert child.on_question(cctx, NZ, o.INIT_LCHILD, inits[-1]) == ()
    [made] = cctx.became
    assert type(made) is LChild1 and made.fwd == NY and made.rev == 1


def test_the_inner_junctions_row_has_the_outer_tunnel_to_its_left_once_reversed():
    """The inner junction's R0 in the new frame had no left neighbour (its own old section was
    there): once it reverses it has one (HAS_LEFT, and it must hear ASM-READY from it), as every
    row of the inner tunnel beside the outer one; without the mark, nothing changes."""
    r0 = LMain(PX, PY, PZ, o.MIDDLE, o.initial_flags(0), initialized=True)
    g = turn.JunctionG(r0, PY, 1, o.LEFT)
    g.fwd, g.side, g.status = PY, PX, o.BACKEND
    g.flags = o.initial_flags(0) | turn._LEFT_LATER
    g.on_question(FakeContext(touching=(PY, PX, PZ)), PY, o.REVERSE_DIRECTION, (1,))
    assert g.rev == 1 and g.fwd == NY
    assert g.flags & o.HAS_LEFT and not g.flags & o.ASM_LEFT
    plain = turn.JunctionG(r0, PY, 1, o.LEFT)
    plain.fwd, plain.side, plain.status = PY, PX, o.BACKEND
    plain.flags = o.initial_flags(0)
    plain.on_question(FakeContext(touching=(PY, PX, PZ)), PY, o.REVERSE_DIRECTION, (1,))
    assert not plain.flags & o.HAS_LEFT and plain.flags & o.ASM_LEFT


def test_an_inner_l_main_past_which_the_countdown_goes_keeps_it_too():
    """J_SIDE countdown 1 to an inner middle L-main (the front already beyond it, as when a second
    turn comes from behind): it passes 0 on ahead, and once that is agreed it keeps its own
    countdown, so that as R0 it knows it is the inner junction's (it sends J_GONE)."""
    m = LMain(PY, PX, PZ, o.MIDDLE, o.initial_flags(o.HAS_RIGHT), initialized=True)
    m.turn = 1
    ctx = FakeContext(touching=(PY, NY, PX, PZ))
    body = (turn.J_SIDE, 1, 2, o.RIGHT, 0)
    assert m.on_question(ctx, NY, o.JUNCTION, body) is None
    assert (PY, o.JUNCTION, (turn.J_SIDE, 0, 2, o.RIGHT, 0)) in ctx.asked
    turn.deciding_reply(m, ctx, PY, o.JUNCTION, (1,))
    assert m.on_question(ctx, NY, o.JUNCTION, body) == (1,)
    assert turn.side_k(m) == 1 and not m.flags & o.HAS_RIGHT
