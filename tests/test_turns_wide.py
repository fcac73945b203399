"""CHANGE-DIRECTION of two tunnels side by side (box a x 4 x 2; roles/turn.py, docs/turns.md
"Side-by-side tunnels"): the tunnel furthest toward the new direction decides, tells the other one
through the question-reply layer (J_SIDE, relayed by the L-child-2 between them), which turns 2
slices further on; the two new sections then run side by side, each in its own two columns.

Whole runs in every execution model, with and without message loss, every move checked by the
authority and the monitors and the trace by ``robomotion trace verify``; and the new roles' rules
one message at a time.
"""

from __future__ import annotations

import asyncio
import itertools

import pytest
from matrix import FAULT_IDS, FAULTS, LEFT_RIGHT, MORE_FAULT_IDS, MORE_FAULTS
from test_roles import FakeContext

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NY, NZ, PX, PY, PZ, unpack
from robomotion_actors.roles import Free, LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.builders import box
from robomotion_actors.runs.scenario import Scenario
from robomotion_actors.transport import Faults

MODELS, IDS = FAULTS + MORE_FAULTS, FAULT_IDS + MORE_FAULT_IDS
TURNS = LEFT_RIGHT


def tunnel(mid: int) -> int:
    """The tunnel of the start layout a module was built in (box a x 4 x 2: 0 at y in {0, 1},
    1 at y in {2, 3}; the builder makes 4 modules an L-group, y before x)."""
    return mid // 4 % 2


def wide_route(model: str, faults: dict, tmp_path, request: str, leg: str, length: int = 8):
    """A box 8 x 4 x 2 on an L-shaped route (+x 3, then ``length`` along the new axis, the turn
    asked after 2 units); also where each tunnel's deciding ``Y`` stood (its Headless role)."""
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 4, 2]},
            "run": {"model": model, "seed": 1, "max_steps": 2000},
            "faults": faults,
            "route": [{"direction": "+x", "length": 3}, {"direction": leg, "length": length}],
            "control": [{"request": request, "at_distance": 2}],
        }
    )
    trace = tmp_path / "wide.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    deciders: dict[int, tuple] = {}

    def watch() -> bool:
        for m in sim.runtime.modules:
            if isinstance(m.role, turn.Headless) and tunnel(m.id) not in deciders:
                deciders[tunnel(m.id)] = unpack(sim.world.pos[m.id])
        return False

    outcome = asyncio.run(sim.run(should_stop=watch))
    return sim, outcome, verify_trace(trace), deciders


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_two_tunnels_side_by_side_turn_two_slices_apart_and_travel_on_side_by_side(
    model, faults, kind, leg, tmp_path
):
    """+x 3, then 8 units along the new axis: the outer tunnel (left: y 2..3; right: y 0..1)
    turns at the slice ``d`` of its ``Y``, the inner one at ``d + 2``; both legs done, the
    request acknowledged, no violation, no deadlock, front skew at most 1, the trace verifies.
    Afterwards both old sections (and the inner junction's rows behind the outer one) are gone
    and the tunnels are aligned: every module of the outer tunnel is in x in {d-1, d}, every
    module of the inner one in x in {d+1, d+2}, z in {0, 1}, and their ends along the new axis
    are at most one row apart (side by side in the new frame, each waiting for the other)."""
    sim, outcome, summary, deciders = wide_route(model, faults, tmp_path, kind, leg)
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]
    assert m["control"][0]["acknowledged"] is not None
    assert summary["ok"] and summary["complete"], summary
    outer, inner = (1, 0) if kind == "turn-left" else (0, 1)
    d = deciders[outer][0]
    assert deciders[outer] == (d, 2 * outer, 0) and deciders[inner] == (d + 2, 2 * inner, 0)
    cells = [unpack(c) for c in sim.world.pos]
    for mid, (x, y, z) in enumerate(cells):
        columns = (d - 1, d) if tunnel(mid) == outer else (d + 1, d + 2)
        assert x in columns and z in (0, 1), (mid, (x, y, z))
        assert y >= 2 if kind == "turn-left" else y <= 1, (mid, (x, y, z))
    ys = [[c[1] for mid, c in enumerate(cells) if tunnel(mid) == t] for t in (0, 1)]
    assert abs(min(ys[0]) - min(ys[1])) <= 1 and abs(max(ys[0]) - max(ys[1])) <= 1, ys


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "sign"), [("turn-left", 1), ("turn-right", -1)])
@pytest.mark.parametrize("model", ["serial", "asynchronous"])
def test_two_tunnels_side_by_side_turn_wherever_the_fronts_are_when_the_request_comes(
    model, kind, sign
):
    """Seeds 1, 3 and 5, requests at steps 5, 27 and 49, without loss and with drop 0.3: every
    run acknowledged, no violation, no deadlock, the centre of mass at least 8 units along the
    new axis after 500 steps, and the robot in four columns (the two new sections side by
    side)."""
    from robomotion_actors.runs.sim import Simulation

    for seed, at, drop in itertools.product((1, 3, 5), (5, 27, 49), (0.0, 0.3)):
        sim = Simulation(
            box(8, 4, 2),
            model=model,
            seed=seed,
            goal=None,
            max_steps=500,
            faults=Faults(drop=drop),
            control=[(kind, at, None)],
        )
        outcome = asyncio.run(sim.run())
        world = sim.runtime.world
        cells = [unpack(world.pos[i]) for i in range(world.n)]
        y = sign * sum(c[1] for c in cells) / world.n
        xs = sorted({c[0] for c in cells})
        case = (seed, at, drop)
        assert outcome.violations == [] and not outcome.metrics["deadlock"], case
        assert outcome.metrics["control"][0]["acknowledged"] is not None, case
        assert y >= 8 and xs == list(range(xs[0], xs[0] + 4)), (case, y, xs)


def test_an_unsteered_robot_two_tunnels_wide_runs_as_before_without_a_turn_request():
    """Without a turn request no module ever takes a junction role, none carries a side-by-side
    countdown, and the box goes along +x."""
    from robomotion_actors.runs.sim import Simulation

    sim = Simulation(box(8, 4, 2), seed=1, goal=3, max_steps=400, faults=Faults())
    outcome = asyncio.run(sim.run())
    assert outcome.metrics["distance"] >= 3 and outcome.violations == []
    assert all(type(m.role).__module__ != turn.__name__ for m in sim.runtime.modules)
    assert all(turn.side_k(m.role) < 0 for m in sim.runtime.modules if isinstance(m.role, LMain))


# -- the rules, one message at a time (left turn: the outer tunnel B at y 2..3 has HAS_LEFT, the
# inner one A at y 0..1 HAS_RIGHT; facing +x with +z up, left is +y) -----------------------------


def alt_front(neighbour: int) -> LMain:
    main = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(neighbour), initialized=True)
    main.pending = (1, o.LEFT)
    return main


def test_the_outer_tunnel_asks_the_inner_one_before_it_takes_the_front_with_the_turn():
    """The outer alt-frontend, complete with the turn pending, asks J_SIDE (countdown 2) of the
    inner tunnel beside it (its -side face: the inner one's L-child-2) and waits; a yes: it asks
    STOP-BEING-FRONTEND with the turn; a no: without it (the turn goes on to the next slice)."""
    for answer, stop in (((1,), (1, o.LEFT, 0)), ((0,), (0,))):
        outer = alt_front(o.HAS_LEFT)
        ctx = FakeContext(touching=(PX, NX, PY, NY, PZ))
        outer.on_tick(ctx)
        assert [(f, b) for f, k, b in ctx.asked if k == o.JUNCTION] == [
            (NY, (turn.J_SIDE, 2, 1, o.LEFT, 0))
        ]
        assert not any(k == o.STOP_BEING_FRONTEND for _, k, _ in ctx.asked)
        outer.on_reply(ctx, NY, o.JUNCTION, answer)
        ctx.asked.clear()
        outer.on_tick(ctx)
        assert [b for f, k, b in ctx.asked if k == o.STOP_BEING_FRONTEND] == [stop]


def test_the_inner_tunnel_takes_the_front_only_where_the_outer_one_has_an_l_group():
    """The inner alt-frontend with the turn pending and no word yet asks sideways (J_PROBE,
    through its own L-child-2) and does not take the front; an L-group of the outer tunnel at its
    slice (yes): it takes the front without the turn, keeping it pending for the next slices."""
    inner = alt_front(o.HAS_RIGHT)
    ctx = FakeContext(touching=(PX, NX, PY, PZ))
    inner.on_tick(ctx)
    assert [(f, b) for f, k, b in ctx.asked if k == o.JUNCTION] == [(PY, (turn.J_PROBE,))]
    assert not any(k == o.STOP_BEING_FRONTEND for _, k, _ in ctx.asked)
    inner.on_reply(ctx, PY, o.JUNCTION, (0, o.FORWARD, 1))  # a free module there: nobody yet
    inner.on_tick(ctx)
    assert not any(k == o.STOP_BEING_FRONTEND for _, k, _ in ctx.asked)
    inner.on_reply(ctx, PY, o.JUNCTION, (1,))
    inner.on_tick(ctx)
    assert [b for f, k, b in ctx.asked if k == o.STOP_BEING_FRONTEND] == [(0,)]
    assert inner.pending == (1, o.LEFT)


def test_the_countdown_goes_along_the_inner_tunnel_and_drops_its_outer_neighbour():
    """J_SIDE to the inner alt-frontend at the outer Y's slice (countdown 2): yes; it drops its
    outer neighbour (HAS_RIGHT: no disassembly wait on the outer tunnel any more), tells the
    L-main behind it to drop its own (countdown 3), takes the front without the turn, and as the
    true-frontend hands the countdown on in INIT-LMAIN: the L-main made there has 1, no outer
    neighbour; the one with 0 is the inner tunnel's Y (T_AGREED: it asks with the turn)."""
    inner = alt_front(o.HAS_RIGHT)
    ctx = FakeContext(touching=(PX, NX, PY, PZ))
    assert inner.on_question(ctx, PY, o.JUNCTION, (turn.J_SIDE, 2, 1, o.LEFT, 0)) == (1,)
    assert turn.side_k(inner) == 2 and not inner.flags & o.HAS_RIGHT and inner.flags & o.DIS_SIDE
    assert (NX, o.JUNCTION, (turn.J_SIDE, 3, 1, o.LEFT, 0)) in ctx.asked
    inner.on_tick(ctx)
    assert [b for f, k, b in ctx.asked if k == o.STOP_BEING_FRONTEND] == [(0,)]
    inner.on_reply(ctx, NX, o.STOP_BEING_FRONTEND, ())
    assert inner.status == o.TRUE_FRONT
    inner.on_reply(ctx, PZ, o.INIT_LCHILD, ())
    inner.on_reply(ctx, PY, o.INIT_LCHILD, ())
    ctx.asked.clear()
    inner.on_tick(ctx)
    [body] = [b for f, k, b in ctx.asked if k == o.INIT_LMAIN]
    free = Free()
    fctx = FakeContext()
    assert free.on_question(fctx, NX, o.INIT_LMAIN, body) == ()
    [made] = fctx.became
    assert turn.side_k(made) == 1 and not made.flags & o.HAS_RIGHT and made.pending == (1, o.LEFT)
    behind = LMain(PX, PY, PZ, o.MIDDLE, o.initial_flags(o.HAS_RIGHT), initialized=True)
    behind.on_question(FakeContext(), PX, o.JUNCTION, (turn.J_SIDE, 3, 1, o.LEFT, 0))
    assert not behind.flags & o.HAS_RIGHT and turn.side_k(behind) < 0
    y = alt_front(0)
    y.flags |= 1 << turn._SIDE_K  # countdown 0: this is the inner tunnel's Y
    yctx = FakeContext(touching=(PX, NX, PY, PZ))
    y.on_tick(yctx)
    assert [b for f, k, b in yctx.asked if k == o.STOP_BEING_FRONTEND] == [(1, o.LEFT, 0)]


def test_an_inner_l_main_that_has_passed_the_turning_slice_says_no():
    """Countdown 0 to a true-frontend or to an alt-frontend that already asked to take the front
    without the turn: it cannot be the Y any more (no)."""
    front = LMain(PX, PY, PZ, o.TRUE_FRONT, o.initial_flags(o.HAS_RIGHT), initialized=True)
    assert front.on_question(FakeContext(), NX, o.JUNCTION, (turn.J_SIDE, 0, 1, o.LEFT, 0)) == (0,)
    asked = alt_front(o.HAS_RIGHT)
    ctx = FakeContext(touching=(PX, NX, PZ))
    ctx.ask(NX, o.STOP_BEING_FRONTEND, (0,))
    assert asked.on_question(ctx, NX, o.JUNCTION, (turn.J_SIDE, 0, 1, o.LEFT, 0)) == (0,)


def test_the_l_child_2_between_the_tunnels_relays_and_answers_for_its_l_group():
    """J_PROBE from its L-main goes outward (nobody there: not yet); from outside it is answered
    at once (an L-group is here); J_SIDE from outside goes to its L-main, and the answer back."""
    child = turn.LChild2(o.MIDDLE, PX, PY, PZ)
    assert child.on_question(FakeContext(), NY, o.JUNCTION, (turn.J_PROBE,)) is None
    ctx = FakeContext(touching=(PY, NY))
    assert child.on_question(ctx, NY, o.JUNCTION, (turn.J_PROBE,)) is None
    assert (PY, o.JUNCTION, (turn.J_PROBE,)) in ctx.asked
    child.on_reply(ctx, PY, o.JUNCTION, (1,))
    assert child.on_question(ctx, NY, o.JUNCTION, (turn.J_PROBE,)) == (1,)
    assert turn.LChild2(o.MIDDLE, PX, PY, PZ).on_question(
        FakeContext(), PY, o.JUNCTION, (turn.J_PROBE,)
    ) == (1,)
    word = (turn.J_SIDE, 2, 1, o.LEFT, 0)
    relay = turn.LChild2(o.MIDDLE, PX, PY, PZ)
    rctx = FakeContext(touching=(PY, NY))
    assert relay.on_question(rctx, PY, o.JUNCTION, word) is None
    assert (NY, o.JUNCTION, word) in rctx.asked
    relay.on_reply(rctx, NY, o.JUNCTION, (1,))
    assert relay.on_question(rctx, PY, o.JUNCTION, word) == (1,)


def test_the_temporary_child_gives_the_corner_its_order_again_and_directs_nobody_while_moving():
    """A PUSH-REQUEST from the corner's module (an old PUSH-ME order reached it last): the
    temporary child gives the corner its order again.  While its own move into the corner is
    under way it directs nobody: beside another tunnel the module beyond the corner is that
    one's (serial, every fault, seed 3, left: one was sent on along +y and cut off)."""
    child = turn.TempChild(o.TRUE_FRONT, PY, PX, PZ, 0, NX)
    ctx = FakeContext(touching=(PX, PZ))
    child.dirty = False
    assert child.on_question(ctx, PX, o.PUSH_REQUEST, ()) is None
    child.on_tick(ctx)
    assert (PX, o.MOVE_DIRECTION, o.order(o.PUSH_ME, PY, PX, PZ)) in ctx.asked
    child.moving = True
    moving = FakeContext(touching=(PX, PZ, NX), changed=(PX,))
    child.dirty = True
    child.on_tick(moving)
    assert moving.asked == []


def test_a_free_module_above_is_no_answer_to_the_level_question():
    """Stacked tunnels: the deciding Y's L-child-1 passes J_LEVEL up; a free module in the place
    of the L-main above (the level above not yet made there) answers with its J_PULL answer,
    which is not a no: the L-child-1 asks again (tried for two by two tunnels: read as a no, the
    inner column's bottom passed its slice and turned one slice late)."""
    child = turn.LChild1(o.ALT_FRONT, PX, PY, PZ)
    ctx = FakeContext(touching=(PZ, NZ))
    word = (turn.J_LEVEL, 1, o.LEFT, 0)
    assert child.on_question(ctx, NZ, o.JUNCTION, word) is None
    child.on_reply(ctx, PZ, o.JUNCTION, (0, o.FORWARD, 1))
    ctx.asked.clear()
    assert child.on_question(ctx, NZ, o.JUNCTION, word) is None
    assert (PZ, o.JUNCTION, word) in ctx.asked
    child.on_reply(ctx, PZ, o.JUNCTION, (0,))
    assert child.on_question(ctx, NZ, o.JUNCTION, word) == (0,)


@pytest.mark.parametrize(("side", "leg"), [("left", "+y"), ("right", "-y")])
def test_a_live_turn_of_two_tunnels_side_by_side_reaches_the_end_of_its_route(side, leg, tmp_path):
    """``robomotion control turn`` on the wall clock, a box 8 x 4 x 2 told to turn as soon as it
    starts: both tunnels acknowledge, every step is clean, the robot goes 3 units along +x, then
    4 along the new axis."""
    import json

    from typer.testing import CliRunner

    from cli.app import app

    scenario = tmp_path / "wide.toml"
    scenario.write_text(
        '[world]\nshape = "box"\nsides = [8, 4, 2]\n[run]\nseed = 1\n'
        f'[[route]]\ndirection = "+x"\nlength = 3\n[[route]]\ndirection = "{leg}"\nlength = 4\n'
    )
    result = CliRunner().invoke(
        app,
        [
            "control", "turn", side, str(scenario), "--after", "0", "--seconds-per-step",
            "0.002", "--max-steps", "1500", "--json",
        ],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    m = json.loads(result.output)
    [record] = m["control"]
    assert record["request"] == f"turn-{side}" and record["acknowledged"] is not None
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]


@pytest.mark.slow
def test_two_tunnels_side_by_side_stay_together_on_a_long_leg_after_the_turn():
    """Box 8 x 4 x 2, serial, turned left at step 30, 1500 steps (more than 100 units along +y):
    no violation, and the two new sections are still side by side, their ends at most 2 rows
    apart.  (Without the side neighbours in the new frame, each section going as a lone
    tunnel, they had drifted 9 rows apart by then, and a box 4 x 4 x 2 came apart in two.)"""
    from robomotion_actors.runs.sim import Simulation

    for a, steps in ((8, 1500), (4, 700)):
        sim = Simulation(
            box(a, 4, 2), seed=1, goal=None, max_steps=steps, control=[("turn-left", 30, None)]
        )
        outcome = asyncio.run(sim.run())
        assert outcome.violations == [] and not outcome.metrics["deadlock"], a
        cells = [unpack(p) for p in sim.runtime.world.pos]
        ys = [[c[1] for mid, c in enumerate(cells) if tunnel(mid) == t] for t in (0, 1)]
        assert min(ys[0]) > 40 if a == 8 else min(ys[0]) > 20, (a, ys)
        assert abs(min(ys[0]) - min(ys[1])) <= 2 and abs(max(ys[0]) - max(ys[1])) <= 2, (a, ys)


def test_the_turn_timing_of_runs_steering_measures_a_box_two_tunnels_wide():
    """``python -m robomotion_actors.runs.steering --turn --width 4`` (the README's figures for
    box 8 x 4 x 2): the turn is acknowledged, the old section goes, nothing is violated."""
    from robomotion_actors.runs.steering import turn_effect

    f = turn_effect(8, width=4, height=2, seed=1)
    assert f["sides"] == [8, 4, 2] and f["violations"] == 0 and not f["deadlock"]
    assert f["acknowledged"] is not None and f["old_section_gone"] is not None
    assert f["full_effect"] > 0
