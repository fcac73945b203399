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
from robomotion_actors.physics.lattice import NX, PX, PY, PZ
from robomotion_actors.roles import LMain
from robomotion_actors.roles import lmain as lm
from robomotion_actors.roles import orders as o
from robomotion_actors.roles.lchild import LChild1
from robomotion_actors.runs.builders import cube
from robomotion_actors.runs.scenario import Scenario
from robomotion_actors.runs.sim import Simulation
from robomotion_actors.runs.steering import reversal_hold, route_plan
from robomotion_actors.transport import Faults

MODELS, IDS = DROPS, DROP_IDS
TURNS = ["turn-left", "turn-right"]


def route(family: str, sides, model: str, drop: float, turn: str, tmp_path, seed: int = 1):
    """One run of the routes sweep's ``family`` (its legs and requests, ``route_plan``), with a
    trace: asserts it clean (every leg done, every request acknowledged, no violation, no
    deadlock, front skew at most 1, the trace verifies, and a route ending with a reversal back
    in at most 1.5 times the steps of the leg before); its metrics."""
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
