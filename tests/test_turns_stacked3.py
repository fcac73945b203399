"""CHANGE-DIRECTION of three stacked tunnels (box a x 2 x 6; roles/turn.py, docs/turns.md "Three
stacked tunnels"): the bottom tunnel decides and asks the middle one (J_LEVEL), which asks the top
one before it answers; each level holds (it waits for the word below) until told, so the levels
commit from the top down and the decider last, and all three turn at the same slice.

Whole runs in every execution model, with and without message loss and with every fault, every
move checked by the authority and the monitors and the trace by ``robomotion trace verify``; and
the middle level's rule one message at a time.
"""

from __future__ import annotations

import asyncio

import pytest
from matrix import FAULT_IDS, FAULTS, LEFT_RIGHT, MORE_FAULT_IDS, MORE_FAULTS
from test_roles import FakeContext

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NZ, PX, PY, PZ, unpack
from robomotion_actors.roles import LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.scenario import Scenario

MODELS, IDS = FAULTS + MORE_FAULTS, FAULT_IDS + MORE_FAULT_IDS
TURNS = LEFT_RIGHT
JUNCTION_MAINS = (turn.Headless, turn.JunctionG, turn.RightG)


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_three_stacked_tunnels_turn_at_one_slice_and_travel_on_stacked(
    model, faults, kind, leg, tmp_path
):
    """Box 8 x 2 x 6, +x 3, then 8 units along the new axis (the turn asked after 2 units): both
    legs done, the request acknowledged, no violation, no deadlock, front skew at most 1, the
    trace verifies; the three junctions at one slice ``d`` (the deciding ``Y`` at it, ``R0`` one
    behind), and afterwards every module of each level in its own cross-section of the new frame
    (x in {d-1, d}, z in its level's two layers), the ends of the three at most two rows apart."""
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 2, 6]},
            "run": {"model": model, "seed": 1, "max_steps": 2000},
            "faults": faults,
            "route": [{"direction": "+x", "length": 3}, {"direction": leg, "length": 8}],
            "control": [{"request": kind, "at_distance": 2}],
        }
    )
    trace = tmp_path / "stacked3.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    level = [unpack(p)[2] // 2 for p in sim.world.pos]
    turned_at: dict[int, set] = {}

    def watch() -> bool:
        for m in sim.runtime.modules:
            if isinstance(m.role, JUNCTION_MAINS):
                x = unpack(sim.world.pos[m.id])[0]
                turned_at.setdefault(level[m.id], set()).add(
                    x if isinstance(m.role, turn.Headless) else x + 1
                )
        return False

    metrics = asyncio.run(sim.run(should_stop=watch)).metrics
    summary = verify_trace(trace)
    assert metrics["violations"] == 0 and not metrics["deadlock"] and metrics["front_skew"] <= 1
    assert [leg["done_at"] is not None for leg in metrics["route"]] == [True, True]
    assert metrics["control"][0]["acknowledged"] is not None
    assert summary["ok"] and summary["complete"], summary
    assert sorted(turned_at) == [0, 1, 2] and len(set.union(*turned_at.values())) == 1, turned_at
    [d] = turned_at[0]
    cells = [unpack(c) for c in sim.world.pos]
    for mid, (x, y, z) in enumerate(cells):
        assert x in (d - 1, d) and z in (2 * level[mid], 2 * level[mid] + 1), (mid, (x, y, z))
        assert y >= 1 if kind == "turn-left" else y <= 0, (mid, (x, y, z))
    ys = [[c[1] for mid, c in enumerate(cells) if level[mid] == lv] for lv in (0, 1, 2)]
    for end in (min, max):
        ends = [end(v) for v in ys]
        assert max(ends) - min(ends) <= 2, ys


def test_stacked_tunnels_may_turn_and_take_any_request_around_it_any_number_stacked():
    """The scenario takes a turn of a box a x 2 x 6 and up, and any request around it (a
    reversal after it, a turn after a reversal, a second turn: tests/test_steer_around_turns.py,
    the sweeps of docs/turns.md), any number stacked (a x 2 x 14, a x 2 x 16, a x 4 x 12 and
    a x 2 x 40 among them: swept up to twelve stacked); of a x 14 x 6 (seven side by side three
    high) a turn, and nothing around it."""
    for sides, control in (
        ([8, 2, 6], [("turn-left", 3)]),
        ([8, 2, 6], [("turn-left", 3), ("reverse", 90), ("turn-left", 120)]),
        ([8, 2, 8], [("turn-left", 3)]),
        ([8, 2, 8], [("turn-left", 3), ("reverse", 90)]),
        ([8, 2, 8], [("turn-left", 3), ("turn-left", 90)]),
        ([8, 2, 10], [("reverse", 3), ("turn-right", 90), ("reverse", 120)]),
        ([8, 2, 16], [("turn-right", 3), ("reverse", 90)]),
        ([8, 2, 16], [("turn-left", 3), ("turn-left", 90)]),
        ([8, 2, 14], [("turn-left", 3), ("reverse", 90), ("turn-right", 120)]),
        ([8, 4, 12], [("turn-left", 3), ("turn-right", 90)]),
        ([4, 2, 40], [("reverse", 3), ("turn-left", 90), ("reverse", 120)]),
        ([8, 14, 2], [("turn-right", 3), ("reverse", 90)]),
    ):
        Scenario.from_dict(
            {
                "world": {"shape": "box", "sides": sides},
                "control": [{"request": r, "at": at} for r, at in control],
            }
        )
    with pytest.raises(ValueError, match="the larger ones turn once, with no other request"):
        Scenario.from_dict(
            {
                "world": {"shape": "box", "sides": [8, 14, 6]},
                "control": [
                    {"request": r, "at": at} for r, at in (("turn-left", 3), ("turn-left", 90))
                ],
            }
        )


def test_the_middle_level_asks_the_one_above_before_it_agrees():
    """J_LEVEL to a middle alt-frontend (a level above and one below): it takes the turn as
    pending and asks the level above (J_LEVEL, through its L-child-1) first; it agrees only once
    that one has, and says no if that one did (then it passes with the bottom, on the word
    below)."""
    word = (turn.J_LEVEL, 1, o.LEFT, 0)
    for above, answer in (((1,), (1,)), ((0,), (0,))):
        mid = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(o.HAS_ABOVE | o.HAS_BELOW), True)
        ctx = FakeContext(touching=(PX, NX, PY, PZ, NZ))
        assert mid.on_question(ctx, NZ, o.JUNCTION, word) is None
        assert ctx.asked == [(PZ, o.JUNCTION, word)] and mid.pending == (1, o.LEFT)
        assert mid.phase == 0
        mid.on_reply(ctx, PZ, o.JUNCTION, above)
        assert mid.on_question(ctx, NZ, o.JUNCTION, word) == answer
        assert (mid.phase == turn.T_AGREED) is (answer == (1,))
        if answer == (0,):
            mid.on_reply(ctx, NZ, o.JUNCTION, (1, o.TRUE_FRONT))  # J_BELOW: the bottom passed
            assert mid.phase == turn.T_PASS


def test_a_middle_level_does_not_decide():
    """A middle alt-frontend with the turn pending waits for the word below (J_BELOW) like any
    level above; it asks nobody above it."""
    mid = LMain(PX, PY, PZ, o.ALT_FRONT, o.initial_flags(o.HAS_ABOVE | o.HAS_BELOW), True)
    mid.pending = (1, o.LEFT)
    ctx = FakeContext(touching=(PX, NX, PY, PZ, NZ))
    mid.on_tick(ctx)
    assert [(f, b) for f, k, b in ctx.asked if k == o.JUNCTION] == [(NZ, (turn.J_BELOW,))]
    assert not any(k == o.STOP_BEING_FRONTEND for _, k, _ in ctx.asked)
