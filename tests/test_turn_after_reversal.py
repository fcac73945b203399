"""CHANGE-DIRECTION after REVERSE-DIRECTION (issue 7; roles/turn.py, docs/turns.md "A turn after a
reversal"): every shape that turns (boxes a x 2 x 2, a x 2 x 4, a x 4 x 2) turns after a
reversal as before one.  The junction's roles read their frame (forward, side, up) from the
L-groups, not from the start layout: reversed, the robot faces -x with its L-children-2 still at
+y, so a left turn (to -y, away from them) is built as a first right turn is, and a right one as
a left one.  Whole runs in every execution model, with and without message loss, every move
checked by the authority and the monitors, the traces by ``robomotion trace verify``.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from matrix import DROP_IDS, DROPS
from test_roles import FakeContext

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NY, PX, PY, PZ
from robomotion_actors.roles import LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.scenario import Scenario, load_scenario

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
MODELS, IDS = DROPS, DROP_IDS
# Facing -x (reversed) with +z up: left is -y, right is +y.
TURNS = [("turn-left", "-y", "+y"), ("turn-right", "+y", "-y")]
BOXES = [(8, 2, 2), (8, 2, 4), (8, 4, 2)]


def run(sides, model: str, drop: float, route: list, control: list, tmp_path):
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": list(sides)},
            "run": {"model": model, "seed": 1, "max_steps": 3000},
            "faults": {"drop": drop},
            "route": [{"direction": d, "length": n} for d, n in route],
            "control": [{"request": r, "at_distance": at} for r, at in control],
        }
    )
    trace = tmp_path / "tar.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    outcome = asyncio.run(sim.run())
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert None not in [leg["done_at"] for leg in m["route"]], m["route"]
    assert all(c["acknowledged"] is not None for c in m["control"]), m["control"]
    summary = verify_trace(trace)
    assert summary["ok"] and summary["complete"] and summary["metrics_mismatch"] == [], summary
    return sim, m


@pytest.mark.parametrize("sides", BOXES, ids=["8x2x2", "8x2x4", "8x4x2"])
@pytest.mark.parametrize(("kind", "leg", "back"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_after_a_reversal_a_turn_and_a_second_reversal_follow_the_route(
    model, drop, kind, leg, back, sides, tmp_path
):
    """+x 3, reversed at 3 units, 4 back along -x, the turn after 3 of them, 4 along the new axis,
    reversed again, 4 back: every leg done, every request acknowledged, every L-main having acted
    on both reversals and the turn; the way back along the new axis in at most 1.5 times the
    steps of the way out; no violation, no deadlock, front_skew at most 1, the trace
    verifies."""
    route = [("+x", 3), ("-x", 4), (leg, 4), (back, 4)]
    control = [("reverse", 3), (kind, 6), ("reverse", 11)]
    sim, m = run(sides, model, drop, route, control, tmp_path)
    assert [(c["request"], c["count"]) for c in m["control"]] == [
        ("reverse", 1),
        (kind, 1),
        ("reverse", 2),
    ]
    done = [leg["done_at"] for leg in m["route"]]
    assert done[3] - done[2] <= 1.5 * (done[2] - done[1]), done
    mains = [x.role for x in sim.runtime.modules if isinstance(x.role, LMain)]
    assert mains and {(r.rev, r.turn) for r in mains} == {(2, 1)}


@pytest.mark.parametrize("sides", BOXES, ids=["8x2x2", "8x2x4", "8x4x2"])
@pytest.mark.parametrize(("model", "drop"), [("serial", 0.3), ("asynchronous", 0.3)])
def test_a_turn_a_reversal_and_a_turn_follow_the_route(model, drop, sides, tmp_path):
    """+x 3, a left turn after 2 units, 4 along +y, reversed, 4 back along -y, a second left turn
    (facing -y: to +x) after 3 of them, 4 along +x: every leg done, every request acknowledged,
    no violation, no deadlock, front_skew at most 1, the trace verifies; every L-main has acted
    on the reversal, and every one that has acted on the second turn faces +x, but the second
    junction's G (at the goal it may still be taking its old section in, in the old frame)."""
    route = [("+x", 3), ("+y", 4), ("-y", 4), ("+x", 4)]
    control = [("turn-left", 2), ("reverse", 7), ("turn-left", 10)]
    sim, m = run(sides, model, drop, route, control, tmp_path)
    mains = [x.role for x in sim.runtime.modules if isinstance(x.role, LMain)]
    assert {r.rev for r in mains} == {1}
    turned = [r for r in mains if r.turn == 2 and not r.flags & o.JUNCTION_G]
    assert turned and all(r.fwd == PX for r in turned)


def test_the_reverse_then_turn_config_reaches_its_goal(tmp_path):
    """configs/reverse_then_turn.toml: a box 8 x 2 x 2, 4 units along +x, reversed, 6 back along
    -x, a left turn, 8 along -y: goal reached, no violation, and the trace verifies."""
    s = load_scenario(CONFIGS / "reverse_then_turn.toml")
    assert [leg.direction for leg in s.route] == ["+x", "-x", "-y"]
    assert [c.request for c in s.control] == ["reverse", "turn-left"]
    trace = tmp_path / "reverse_then_turn.jsonl"
    outcome = asyncio.run(s.to_simulation(trace_path=str(trace)).run())
    m = outcome.metrics
    assert m["reached"] and m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    summary = verify_trace(trace)
    assert summary["ok"] and summary["complete"] and summary["metrics_mismatch"] == []


def test_a_reversed_front_takes_a_turn_in_its_own_frame():
    """A true-frontend facing -x after a reversal (rev 1, L-children-2 still at +y) takes a left
    turn as pending: its new forward is -y, away from its side (a first right turn's junction);
    an alt-frontend that was a backend before the reversal (another L-group may stand beyond it)
    does not take it, and the controller's request is repeated until a front does."""
    front = LMain(NX, PY, PZ, o.TRUE_FRONT, o.initial_flags(0), initialized=True, rev=1)
    ctx = FakeContext(touching=(NX, PX, PY, PZ))
    front.on_tell(ctx, o.CONTROLLER_FACE, o.CHANGE_DIRECTION, (1, o.LEFT))
    assert front.pending == (1, o.LEFT)
    assert turn.turned(NX, PZ, o.LEFT) == NY  # the opposite of its side, +y
    reversed_back = LMain(NX, PY, PZ, o.ALT_FRONT, o.initial_flags(0), initialized=True, rev=1)
    reversed_back.phase = 2  # F_REVERSED: it was a backend
    reversed_back.on_tell(ctx, o.CONTROLLER_FACE, o.CHANGE_DIRECTION, (1, o.LEFT))
    assert reversed_back.pending is None and ctx.to_ctl == []


def test_the_routes_sweep_of_runs_steering_plans_and_checks_each_family():
    """``python -m robomotion_actors.runs.steering --routes ...`` (the robustness figures of
    docs/turns.md): each family's legs follow its requests (facing -x a left turn goes to -y; a U
    turns the same way twice, an S both ways), an unknown family is refused, and one run of a
    turn after a reversal passes with every leg done."""
    from robomotion_actors.runs.steering import ROUTES, route_plan, route_run

    assert route_plan("reverse-after-turn", "turn-right")[0] == [("+x", 3), ("-y", 4), ("+y", 4)]
    assert [d for d, _ in route_plan("u", "turn-left")[0]] == ["+x", "+y", "-x", "+x"]
    assert [d for d, _ in route_plan("s", "turn-left")[0]] == ["+x", "+y", "+x", "-x"]
    legs, requests, back = route_plan("turn-after-reversal", "turn-left")
    assert [d for d, _ in legs] == ["+x", "-x", "-y", "+y"] and back
    assert [k for k, _ in requests] == ["reverse", "turn-left", "reverse"]
    assert route_plan("turn-reverse-turn", "turn-left")[0][-1] == ("+x", 4)
    legs, requests, back = route_plan("turn-reverse-reverse", "turn-right")
    assert legs == [("+x", 3), ("-y", 4), ("+y", 4), ("-y", 4)] and back
    assert [k for k, _ in requests] == ["turn-right", "reverse", "reverse"]
    assert route_plan("l", "turn-right") == ([("+x", 3), ("-y", 8)], [("turn-right", 2)], False)
    assert set(ROUTES) == {
        "l",
        "reverse-after-turn",
        "turn-reverse-reverse",
        "u",
        "s",
        "turn-after-reversal",
        "turn-reverse-turn",
    }
    with pytest.raises(ValueError, match="unknown route family"):
        route_plan("zigzag", "turn-left")
    r = route_run("turn-after-reversal", (8, 2, 2), 1, "serial", 0.0, "turn-left")
    assert r["ok"] and r["violations"] == 0 and not r["deadlock"] and None not in r["legs_done_at"]
