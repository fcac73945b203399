"""CHANGE-DIRECTION, stage (a): a robot one tunnel wide (box a x 2 x 2) turns left
(roles/turn.py, docs/turns.md).

Whole runs in every execution model, with and without message loss: the junction forms through
the roles, the old section is taken apart through it, and the robot goes on along +y; every move
is checked by the authority and the monitors, and the trace by ``robomotion trace verify``.
"""

from __future__ import annotations

import asyncio

import pytest

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NY, PX, PY, PZ, unpack
from robomotion_actors.roles import LChild, LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.builders import box
from robomotion_actors.runs.scenario import Scenario, ScenarioError
from robomotion_actors.transport import Faults

MODELS = [
    ("serial", 0.0),
    ("serial", 0.3),
    ("synchronous", 0.0),
    ("synchronous", 0.3),
    ("asynchronous", 0.0),
    ("asynchronous", 0.3),
]
IDS = [f"{m}-drop-{d}" for m, d in MODELS]


def test_left_and_right_are_seen_facing_forward_with_up_up():
    """Facing +x with +z up, left is +y and right -y; facing -x (after a reversal), left is -y."""
    assert turn.turned(PX, PZ, o.LEFT) == PY
    assert turn.turned(PX, PZ, o.RIGHT) == NY
    assert turn.turned(NX, PZ, o.LEFT) == NY


def l_route(model: str, drop: float, tmp_path):
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 2, 2]},
            "run": {"model": model, "seed": 1, "max_steps": 1500},
            "faults": {"drop": drop},
            "route": [{"direction": "+x", "length": 3}, {"direction": "+y", "length": 4}],
            "control": [{"request": "turn-left", "at_distance": 2}],
        }
    )
    trace = tmp_path / "turn.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    return sim, asyncio.run(sim.run()), verify_trace(trace)


@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_a_robot_one_tunnel_wide_turns_left_and_reaches_the_end_of_an_l_shaped_route(
    model, drop, tmp_path
):
    """A route of 3 units along +x, then 4 along +y, with turn-left requested after 2 units: the
    request is acknowledged, both legs are done (the centre of mass came 4 units along +y after
    the turn), with no violation, no deadlock, and the trace passes verify."""
    sim, outcome, summary = l_route(model, drop, tmp_path)
    m = outcome.metrics
    assert outcome.violations == [] and not m["deadlock"]
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]
    [record] = m["control"]
    assert record["request"] == "turn-left" and record["acknowledged"] is not None
    assert summary["ok"] and summary["metrics_mismatch"] == [], summary


def test_after_the_turn_the_old_section_is_gone_and_the_robot_travels_along_plus_y():
    """Serial, turn-left at step 30, 400 steps: the centre of mass stops going along x and goes
    along +y; every module is an ordinary L-group module or free, in the new frame (no junction
    role left), and every L-main acknowledged the one turn."""
    sums: list[tuple[float, float]] = []
    holder = {}

    def centre(t: int, d: float) -> None:
        world = holder["sim"].runtime.world
        cells = [unpack(world.pos[i]) for i in range(world.n)]
        sums.append((sum(c[0] for c in cells) / len(cells), sum(c[1] for c in cells) / len(cells)))

    from robomotion_actors.runs.sim import Simulation

    sim = Simulation(
        box(8, 2, 2),
        seed=1,
        goal=None,
        max_steps=400,
        control=[("turn-left", 30, None)],
        progress=centre,
    )
    holder["sim"] = sim
    outcome = asyncio.run(sim.run())
    assert outcome.violations == [] and not outcome.metrics["deadlock"]
    (x0, _), (x1, y1), (x2, y2) = sums[0], sums[299], sums[399]
    assert x1 > x0 + 1 and abs(x2 - x1) < 0.05  # went along +x, then no more
    assert y2 - y1 > 5  # along +y at about a unit every 10 steps
    roles = [m.role for m in sim.runtime.modules]
    assert {type(r) for r in roles} <= {LMain, turn.LChild1, turn.LChild2, turn.Free}
    assert all(r.fwd == PY for r in roles if isinstance(r, (LMain, LChild)))
    assert all(r.turn == 1 for r in roles if isinstance(r, LMain))


def test_an_unsteered_robot_one_tunnel_wide_runs_as_before_without_a_turn_request():
    """The turn code acts only on a turn request: without one, the same box goes along +x, and
    no module ever takes a junction role."""
    from robomotion_actors.runs.sim import Simulation

    sim = Simulation(box(8, 2, 2), seed=1, goal=3, max_steps=400, faults=Faults())
    outcome = asyncio.run(sim.run())
    assert outcome.metrics["distance"] >= 3
    assert outcome.violations == [] and not outcome.metrics["deadlock"]
    assert all(type(m.role).__module__ != turn.__name__ for m in sim.runtime.modules)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"world": {"size": 4}, "control": [{"request": "turn-left", "at": 3}]}, "one tunnel"),
        (
            {
                "world": {"shape": "box", "sides": [8, 2, 4]},
                "control": [{"request": "turn-left", "at": 3}],
            },
            "one tunnel",
        ),
        (
            {
                "world": {"shape": "box", "sides": [8, 2, 2]},
                "control": [{"request": "turn-left", "at": 3}, {"request": "reverse", "at": 9}],
            },
            "the one request",
        ),
        ({"control": [{"request": "turn-right", "at": 3}]}, "not implemented yet"),
    ],
    ids=["cube", "two-stacked", "turn-and-reverse", "right"],
)
def test_what_turns_cannot_do_yet_is_refused_in_one_line(data, message):
    """Turns are built for a robot one tunnel wide, one turn-left a run: anything else is a
    one-line ScenarioError, not a run that never turns."""
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_the_controller_numbers_turns_apart_from_reversals_and_waits_for_their_own_ack():
    """CHANGE-DIRECTION carries (count, LEFT); an ACK-REVERSE-DIRECTION does not acknowledge
    it, an ACK-CHANGE-DIRECTION of the same count does."""
    from robomotion_actors.runs.sim import Simulation

    sim = Simulation(box(8, 2, 2), seed=1, goal=None, max_steps=10)
    controller, rt = sim.controller, sim.runtime
    sent = []
    rt.broadcast = lambda targets, kind, body: sent.append((kind, body))
    controller.request("turn-left")
    controller.step(1)
    assert sent == [(o.CHANGE_DIRECTION, (1, o.LEFT))]
    rt.controller_inbox = [(0, o.ACK_REVERSE_DIRECTION, (1,))]
    controller.step(2)
    assert controller.current is not None
    rt.controller_inbox = [(0, o.ACK_CHANGE_DIRECTION, (1,))]
    controller.step(3)
    assert controller.idle and controller.done[0].acknowledged == 3
