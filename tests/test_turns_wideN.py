"""CHANGE-DIRECTION of three or four tunnels side by side, one high (boxes a x 6 x 2, a x 8 x 2;
roles/turn.py, docs/turns.md "More tunnels side by side"): the outer tunnel (none toward the new
direction) decides and tells the one inside it (J_SIDE, countdown 2); a middle tunnel, told, is
the outer one for the next: its ``Y`` (countdown 0) tells the one inside it before it takes the
front, so tunnel ``k`` from the outer one turns ``2 k`` slices on; in the new frame a middle
tunnel's rows have a neighbour on both sides.

Whole runs in every execution model, with and without message loss, every move checked by the
authority and the monitors and the trace by ``robomotion trace verify``; and the middle tunnel's
rule one message at a time.  The helper :func:`turned_route` serves the stacked and grid tests
(tests/test_turns_grid.py) too.
"""

from __future__ import annotations

import asyncio

import pytest
from matrix import FAULT_IDS, FAULTS, LEFT_RIGHT
from test_roles import FakeContext

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NY, PX, PY, PZ, unpack
from robomotion_actors.roles import LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.scenario import Scenario

MODELS, IDS = FAULTS, FAULT_IDS
TURNS = LEFT_RIGHT


def turned_route(sides, model, faults, tmp_path, request, leg, *, seed=1, length=8, first=3):
    """A box ``sides`` on an L-shaped route (+x ``first``, the turn asked after ``first - 1``
    units, then ``length`` along the new axis).  Returns the simulation, the outcome, the trace's
    verification, each module's tunnel ``(lane, level)`` at the start (``y // 2``, ``z // 2``)
    and where each tunnel's deciding ``Y`` stood (its Headless role, first seen)."""
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": list(sides)},
            "run": {"model": model, "seed": seed, "max_steps": 3000},
            "faults": faults,
            "route": [{"direction": "+x", "length": first}, {"direction": leg, "length": length}],
            "control": [{"request": request, "at_distance": first - 1}],
        }
    )
    trace = tmp_path / "turned.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    home = [(unpack(p)[1] // 2, unpack(p)[2] // 2) for p in sim.world.pos]
    deciders: dict[tuple, tuple] = {}

    def watch() -> bool:
        for m in sim.runtime.modules:
            if isinstance(m.role, turn.Headless) and home[m.id] not in deciders:
                deciders[home[m.id]] = unpack(sim.world.pos[m.id])
        return False

    outcome = asyncio.run(sim.run(should_stop=watch))
    return sim, outcome, verify_trace(trace), home, deciders


def check_turned(sides, kind, sim, outcome, summary, home, deciders, *, ends=2) -> None:
    """Both legs done, the request acknowledged, no violation, no deadlock, front skew at most 1,
    the trace verifies; lane ``k`` counted from the outer one (left: the highest ``y``; right:
    the lowest) turned ``2 k`` slices after the outer lane's decider ``d``, every level of a lane
    at the same slice; afterwards every module of each tunnel in its own cross-section of the new
    frame (lane ``k``: x in {d-1+2k, d+2k}; its level's two layers; so its old section is gone),
    none behind its own junction rows, and the ends of the tunnels along the new axis at most
    ``ends`` rows apart."""
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1, m["front_skew"]
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]
    assert m["control"][0]["acknowledged"] is not None
    assert summary["ok"] and summary["complete"], summary
    lanes, levels = sides[1] // 2, sides[2] // 2
    left = kind == "turn-left"

    def k_of(lane: int) -> int:  # how many lanes in from the outer one
        return lanes - 1 - lane if left else lane

    assert sorted(deciders) == sorted((a, b) for a in range(lanes) for b in range(levels))
    outer = lanes - 1 if left else 0
    d = deciders[(outer, 0)][0]
    for (lane, level), (x, y, z) in deciders.items():
        assert (x, y, z) == (d + 2 * k_of(lane), 2 * lane, 2 * level), deciders
    ys: dict[tuple, list] = {}
    for mid, (x, y, z) in enumerate(unpack(c) for c in sim.world.pos):
        lane, level = home[mid]
        k = k_of(lane)
        assert x in (d - 1 + 2 * k, d + 2 * k) and z in (2 * level, 2 * level + 1), (mid, x, y, z)
        assert y >= 2 * lane if left else y <= 2 * lane + 1, (mid, (x, y, z))
        ys.setdefault(home[mid], []).append(y)
    for end in (min, max):
        found = [end(v) for v in ys.values()]
        assert max(found) - min(found) <= ends, ys


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_three_tunnels_side_by_side_turn_two_slices_apart_each(model, faults, kind, leg, tmp_path):
    """Box 8 x 6 x 2, +x 3, then 8 units along the new axis: the outer tunnel turns at ``d``, the
    middle one at ``d + 2``, the inner one at ``d + 4``, and afterwards they run side by side,
    each in its own two columns (:func:`check_turned`)."""
    sides = (8, 6, 2)
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run)


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_four_tunnels_side_by_side_turn_two_slices_apart_each(model, faults, kind, leg, tmp_path):
    """Box 8 x 8 x 2: the four lanes turn at ``d``, ``d + 2``, ``d + 4``, ``d + 6``."""
    sides = (8, 8, 2)
    run = turned_route(sides, model, faults, tmp_path, kind, leg)
    check_turned(sides, kind, *run)


def test_a_middle_tunnel_told_its_countdown_tells_the_one_inside_it_before_it_turns():
    """A middle alt-frontend (tunnels on both sides) told countdown 0 (left turn: its outer
    neighbour, at +side, is dropped; the inner one, at -side, stays): it asks the tunnel inside
    it J_SIDE with countdown 2 (through its -side face) and does not take the front; on the
    answer it asks STOP-BEING-FRONTEND with the turn (it is that tunnel's ``Y``)."""
    main = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(o.HAS_LEFT), initialized=True)
    main.pending = (1, o.LEFT)
    main.flags |= 1 << turn._SIDE_K  # countdown 0 (k + 1 = 1)
    assert turn.side_k(main) == 0 and turn.may_turn(main, o.LEFT)
    ctx = FakeContext(touching=(PX, NX, PY, NY, PZ))
    main.on_tick(ctx)
    assert [(f, b) for f, k, b in ctx.asked if k == o.JUNCTION] == [
        (NY, (turn.J_SIDE, 2, 1, o.LEFT, 0))
    ]
    assert not any(k == o.STOP_BEING_FRONTEND for _, k, _ in ctx.asked)
    main.on_reply(ctx, NY, o.JUNCTION, (1,))
    ctx.asked.clear()
    main.on_tick(ctx)
    assert main.phase == turn.T_AGREED
    assert [b for f, k, b in ctx.asked if k == o.STOP_BEING_FRONTEND] == [(1, o.LEFT, 0)]


def test_a_middle_tunnel_not_yet_told_waits_for_the_outer_one_like_an_inner_tunnel():
    """A middle alt-frontend with the turn pending and no countdown: it probes toward the new
    direction (J_PROBE, left turn: +side) and does not take the front until an L-group of the
    tunnel there stands at its slice."""
    main = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(o.HAS_LEFT | o.HAS_RIGHT), True)
    main.pending = (1, o.LEFT)
    ctx = FakeContext(touching=(PX, NX, PY, NY, PZ))
    main.on_tick(ctx)
    assert [(f, b) for f, k, b in ctx.asked if k == o.JUNCTION] == [(PY, (turn.J_PROBE,))]
    assert not any(k == o.STOP_BEING_FRONTEND for _, k, _ in ctx.asked)
    main.on_reply(ctx, PY, o.JUNCTION, (1,))
    main.on_tick(ctx)
    assert [b for f, k, b in ctx.asked if k == o.STOP_BEING_FRONTEND] == [(0,)]


def test_a_middle_junction_waits_for_the_inner_tunnel_and_tells_the_outer_one():
    """A middle tunnel's ``R0`` (left turn: ``JunctionG``) is both: it waits for the inner
    tunnel's J_GONE (``_SIDE_WAIT``) and tells the outer one its own (``_SIDE_INNER``); its
    PULLER's row has a neighbour on both sides in the new frame."""
    r0 = LMain(PX, PY, PZ, o.MIDDLE, o.initial_flags(o.HAS_LEFT), initialized=True)
    r0.flags |= 2 << turn._SIDE_K  # told countdown 1
    g = turn.JunctionG(r0, PY, 1, o.LEFT)
    assert g.flags & turn._SIDE_WAIT and g.flags & turn._SIDE_INNER
    assert turn.new_side(g.flags) == o.HAS_LEFT | o.HAS_RIGHT
