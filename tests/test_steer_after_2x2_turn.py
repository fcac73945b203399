"""Requests after a turn of two by two tunnels, and such a turn after a reversal (box a x 4 x 4;
issue 7, docs/turns.md "Requests after a turn of two by two tunnels"): a REVERSE-DIRECTION
after the turn takes the four new sections back along the new axis, and a turn after a
reversal is built as for the other shapes (reversed, the robot faces -x with its L-children-2
still at +y: a left turn is built as a first right one).  No role had to change: the controller
tells the four tunnels apart by the tunnel each module was built in (as for two tunnels side by
side), and what the side-by-side and stacked cases needed is per level or per lane.  Whole runs
in every execution model, with and without message loss, every move checked by the authority
and the monitors, the traces by ``robomotion trace verify``.  A second turn of two by two
tunnels is built too (tests/test_steer_around_turns.py; the U route's run with a front skew of
2 was the stacked tunnels' reversal, fixed in roles/lmain.py).
"""

from __future__ import annotations

import asyncio

import pytest
from matrix import DROP_IDS, DROPS

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import unpack
from robomotion_actors.roles import LMain
from robomotion_actors.runs.controller import ControlError
from robomotion_actors.runs.scenario import Scenario

MODELS, IDS = DROPS, DROP_IDS


def square_run(model: str, drop: float, route: list, control: list, tmp_path):
    """A box 8 x 4 x 4 on ``route`` with ``control``: the simulation, its metrics, and each
    module's tunnel of the start layout ``(lane, level)``; asserts the run clean: every leg done,
    every request acknowledged, no violation, no deadlock, front_skew at most 1, the trace
    verifies."""
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 4, 4]},
            "run": {"model": model, "seed": 1, "max_steps": 2000},
            "faults": {"drop": drop},
            "route": [{"direction": d, "length": n} for d, n in route],
            "control": [{"request": r, "at_distance": at} for r, at in control],
        }
    )
    trace = tmp_path / "square.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    start = [(unpack(p)[1] // 2, unpack(p)[2] // 2) for p in sim.world.pos]
    outcome = asyncio.run(sim.run())
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert None not in [leg["done_at"] for leg in m["route"]], m["route"]
    assert all(c["acknowledged"] is not None for c in m["control"]), m["control"]
    summary = verify_trace(trace)
    assert summary["ok"] and summary["complete"] and summary["metrics_mismatch"] == [], summary
    return sim, m, start


def assert_four_sections_across(sim, start) -> None:
    """Every module of a tunnel in its own cross-section of a section along y: its lane's two
    columns (x), the two lanes' apart, and its level's two layers (z)."""
    cells = [unpack(c) for c in sim.world.pos]
    columns = {}
    for mid, (x, _, z) in enumerate(cells):
        lane, level = start[mid]
        assert z in (2 * level, 2 * level + 1), (mid, cells[mid])
        columns.setdefault(start[mid], set()).add(x)
    assert len(columns) == 4 and all(len(c) == 2 for c in columns.values()), columns
    for level in (0, 1):
        assert columns[(0, level)] == columns[(0, 0)] and columns[(1, level)] == columns[(1, 0)]
    assert not columns[(0, 0)] & columns[(1, 0)], columns


# Facing +x with +z up, left is +y; the way back after the turn is the opposite.
AFTER = [("turn-left", "+y", "-y"), ("turn-right", "-y", "+y")]


@pytest.mark.parametrize(("kind", "leg", "back"), AFTER, ids=["left", "right"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_after_a_two_by_two_turn_a_reversal_takes_the_four_tunnels_back_along_the_new_axis(
    model, drop, kind, leg, back, tmp_path
):
    """+x 3, the turn after 2 units, 4 units along the new axis, the reversal, 4 units back:
    clean (above), the way back in at most 1.5 times the steps of the way out, every L-main
    having acted on the turn and the reversal once and facing back; the four tunnels still four
    sections side by side and stacked, their fronts (along the way back) at most a row apart."""
    route = [("+x", 3), (leg, 4), (back, 4)]
    sim, m, start = square_run(model, drop, route, [(kind, 2), ("reverse", 7)], tmp_path)
    done = [leg["done_at"] for leg in m["route"]]
    assert done[2] - done[1] <= 1.5 * (done[1] - done[0]), done
    mains = [x.role for x in sim.runtime.modules if isinstance(x.role, LMain)]
    assert mains and {(r.turn, r.rev) for r in mains} == {(1, 1)}
    assert len({r.fwd for r in mains}) == 1
    assert_four_sections_across(sim, start)
    cells = [unpack(c) for c in sim.world.pos]
    ys = {t: [c[1] for mid, c in enumerate(cells) if start[mid] == t] for t in set(start)}
    fronts = [min(v) if back == "-y" else max(v) for v in ys.values()]
    assert max(fronts) - min(fronts) <= 1, ys


# Facing -x (reversed) with +z up: left is -y, right is +y.
BEFORE = [("turn-left", "-y", "+y"), ("turn-right", "+y", "-y")]


@pytest.mark.parametrize(("kind", "leg", "back"), BEFORE, ids=["left", "right"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_after_a_reversal_two_by_two_tunnels_turn_and_reverse_again(
    model, drop, kind, leg, back, tmp_path
):
    """+x 3, reversed at 3 units, 4 back along -x, the turn after 3 of them, 4 along the new
    axis, reversed again, 4 back: clean (above), the requests counted (reversals and turns
    apart), every L-main having acted on both reversals and the turn, the way back along the
    new axis in at most 1.5 times the steps of the way out, and the four tunnels four sections
    across the new axis."""
    route = [("+x", 3), ("-x", 4), (leg, 4), (back, 4)]
    control = [("reverse", 3), (kind, 6), ("reverse", 11)]
    sim, m, start = square_run(model, drop, route, control, tmp_path)
    assert [(c["request"], c["count"]) for c in m["control"]] == [
        ("reverse", 1),
        (kind, 1),
        ("reverse", 2),
    ]
    done = [leg["done_at"] for leg in m["route"]]
    assert done[3] - done[2] <= 1.5 * (done[2] - done[1]), done
    mains = [x.role for x in sim.runtime.modules if isinstance(x.role, LMain)]
    assert mains and {(r.rev, r.turn) for r in mains} == {(2, 1)}
    assert_four_sections_across(sim, start)


def test_two_by_two_tunnels_take_a_reversal_with_a_turn_and_a_second_turn():
    """The scenario takes a reversal after a turn, a turn after a reversal and a second turn of a
    box a x 4 x 4 (tests/test_steer_around_turns.py runs them), and of boxes a x 4 x 6 and
    a x 2 x 14 too (up to six side by side, any number stacked); of a box a x 14 x 6 (seven side
    by side three high) a turn and nothing after it; the controller likewise, live."""
    from robomotion_actors.runs.builders import box
    from robomotion_actors.runs.sim import Simulation

    for sides in ([8, 4, 4], [8, 4, 6], [8, 2, 14]):
        world = {"world": {"shape": "box", "sides": sides}}
        for requests in (
            ["turn-left", "reverse"],
            ["reverse", "turn-right", "reverse"],
            ["turn-left", "reverse", "turn-right"],
            ["turn-left", "turn-left"],
        ):
            control = [{"request": r, "at": 3 + 10 * i} for i, r in enumerate(requests)]
            Scenario.from_dict({**world, "control": control})
    taller = {"world": {"shape": "box", "sides": [8, 14, 6]}}
    Scenario.from_dict({**taller, "control": [{"request": "turn-left", "at": 3}]})
    with pytest.raises(ValueError, match="the larger ones turn once, with no other request"):
        Scenario.from_dict(
            {
                **taller,
                "control": [
                    {"request": "turn-left", "at": 3},
                    {"request": "turn-right", "at": 90},
                ],
            }
        )
    ctl = Simulation(box(8, 4, 4), seed=1, goal=None, max_steps=10).controller
    kinds = ["reverse", "turn-right", "reverse", "turn-left"]
    for kind in kinds:
        ctl.request(kind)
    assert [r["request"] for r in ctl.records()] == kinds
    tall = Simulation(box(8, 2, 14), seed=1, goal=None, max_steps=10).controller
    for kind in kinds:
        tall.request(kind)
    tall = Simulation(box(8, 14, 6), seed=1, goal=None, max_steps=10).controller
    tall.request("turn-left")
    with pytest.raises(ControlError, match="the larger ones turn once, with no other request"):
        tall.request("turn-right")
