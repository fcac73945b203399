"""REVERSE-DIRECTION after a turn, and during one (issue 7; roles/turn.py, docs/turns.md).

After a turn the robot is an ordinary robot in the new frame: a reversal takes it back along the
new axis.  One that arrives while the junction still takes the old section in is held by the
L-mains themselves (not acted on, not acknowledged: the controller repeats it) until the
junction is gone; then the new section's backend acts on it and passes it on to the L-mains
ahead (question-reply), as any reversal.  Whole runs in every execution model, with and without
message loss, every move checked by the authority and the monitors, the traces by
``robomotion trace verify``.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from matrix import DROP_IDS, DROPS
from test_roles import FakeContext

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NY, NZ, PX, PY, PZ, pack, unpack
from robomotion_actors.physics.rules import SLIDE
from robomotion_actors.roles import Free, LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.builders import box
from robomotion_actors.runs.controller import tunnel_of_cell
from robomotion_actors.runs.scenario import Scenario, load_scenario
from robomotion_actors.runs.sim import Simulation
from robomotion_actors.runtime.actor import MOVED
from robomotion_actors.transport import Faults

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
MODELS, IDS = DROPS, DROP_IDS
TURNS = [("turn-left", "+y", "-y"), ("turn-right", "-y", "+y")]


# -- the L-mains' rule, one at a time -----------------------------------------------------------


def test_after_a_turn_only_a_backend_of_the_new_section_acts_on_the_controllers_reversal():
    """REVERSE-DIRECTION (1, 1): sent after one turn.  An L-main of the old section (no turn acted
    on) and a middle one of the new section hold it (no reversal, no acknowledgement); the new
    section's backend acts on it, tells the L-main ahead, and acknowledges; the middle one acts
    when that L-main asks it."""
    old = LMain(PX, PY, PZ, o.BACKEND, o.initial_flags(0), initialized=True)
    ctx = FakeContext(touching=(PX, NX, PY, PZ))
    old.on_tell(ctx, o.CONTROLLER_FACE, o.REVERSE_DIRECTION, (1, 1))
    assert old.rev == 0 and ctx.to_ctl == [] and ctx.asked == []
    middle = LMain(PY, PX, PZ, o.MIDDLE, o.initial_flags(0), initialized=True)
    middle.turn = 1
    middle.on_tell(ctx, o.CONTROLLER_FACE, o.REVERSE_DIRECTION, (1, 1))
    assert middle.rev == 0 and ctx.to_ctl == []
    back = LMain(PY, PX, PZ, o.BACKEND, o.initial_flags(0), initialized=True)
    back.turn = 1
    bctx = FakeContext(touching=(PY, PX, PZ))
    back.on_tell(bctx, o.CONTROLLER_FACE, o.REVERSE_DIRECTION, (1, 1))
    assert back.rev == 1 and back.fwd == NY and back.status == o.ALT_FRONT
    assert (PY, o.REVERSE_DIRECTION, (1,)) in bctx.asked
    assert bctx.to_ctl == [(o.ACK_REVERSE_DIRECTION, (1,))]
    # the middle L-main, asked by the L-main behind it (the backend that reversed)
    assert middle.on_question(ctx, NY, o.REVERSE_DIRECTION, (1,)) == ()
    assert middle.rev == 1 and middle.fwd == NY
    # once reversed, each acknowledges the repeated broadcast
    middle.on_tell(ctx, o.CONTROLLER_FACE, o.REVERSE_DIRECTION, (1, 1))
    assert ctx.to_ctl == [(o.ACK_REVERSE_DIRECTION, (1,))]


def test_without_a_turn_every_l_main_acts_on_the_reversal_as_before():
    """A reversal in a run with no turn carries no count of turns: a middle L-main acts on it at
    once (Algorithm 5)."""
    middle = LMain(PX, PY, PZ, o.MIDDLE, o.initial_flags(0), initialized=True)
    ctx = FakeContext(touching=(PX, NX, PY, PZ))
    middle.on_tell(ctx, o.CONTROLLER_FACE, o.REVERSE_DIRECTION, (1,))
    assert middle.rev == 1 and middle.fwd == NX
    assert ctx.to_ctl == [(o.ACK_REVERSE_DIRECTION, (1,))]


def test_the_junctions_g_holds_the_reversal_until_the_old_section_is_gone():
    """``R0`` as the old frame's G (JUNCTION_G) holds it, a backend though it is."""
    r0 = LMain(PX, PY, PZ, o.MIDDLE, o.initial_flags(0), initialized=True)
    g = turn.JunctionG(r0, PY, 1, o.LEFT)
    g.status = o.BACKEND
    assert turn.holds_reverse(g, 1)
    g.flags &= ~o.JUNCTION_G
    assert not turn.holds_reverse(g, 1)
    assert turn.holds_reverse(g, 2)  # a turn it has not acted on: not its turn


def test_the_pushers_child_takes_the_new_row_0s_path_order_after_a_reversal():
    """A PUSHER's temporary child left at home becomes the path module of the new row 0 when its
    L-child-1 gives the order, also in the reversed direction (a newer count of reversals)."""
    pusher = turn.Pusher(PY, PX, PZ, 0, 1)
    ctx = FakeContext()
    pusher.on_question(ctx, NX, o.MOVE_DIRECTION, o.order(o.PUSH_ME, NY, PX, PZ, 0, 1))
    assert isinstance(ctx.became[-1], Free) and ctx.became[-1].fwd == NY
    stale = turn.Pusher(PY, PX, PZ, 0, 1)
    sctx = FakeContext()
    stale.on_question(sctx, NX, o.MOVE_DIRECTION, o.order(o.PUSH_ME, NY, PX, PZ, 0, 0))
    assert sctx.became == []  # the other way, but no reversal: not its order


def test_a_temporary_child_that_slid_in_alone_does_not_go_back_to_its_place():
    """The temporary child slides into the corner alone (the module behind comes by itself): as a
    free module there it does not fill the L-child place it left (made the temporary child again,
    it could go to and fro forever) until its next order."""
    child = turn.TempChild(o.MIDDLE, PY, PX, PZ, 0, NX)
    ctx = FakeContext(touching=(NX, NZ))
    child.on_reply(ctx, NX, o.JUNCTION, (0, o.WAIT_PULL, 0))
    assert ctx.moves == [(PX, SLIDE)]
    mctx = FakeContext()
    child.on_moved(mctx, MOVED)
    [free] = mctx.became
    assert free.order == o.FORWARD
    tick = FakeContext(touching=(NZ, PY))
    free.on_tick(tick)
    assert tick.moves == []  # not into NX; ahead is taken
    free.on_question(FakeContext(), NX, o.MOVE_DIRECTION, o.order(o.FORWARD, PY, PX, PZ, 0, 0))
    free.on_tick(tick := FakeContext(touching=(NZ, PY)))
    assert tick.moves == [(NX, SLIDE)]  # its next order: an empty L-child place is filled


def test_the_controller_counts_a_one_tunnel_wide_robots_tunnels_by_level_after_a_turn():
    """After a turn the cross-section lies across x: an acknowledgement from a module far along
    +y still counts for its level's tunnel; the reversal carries the count of turns."""
    sim = Simulation(box(8, 2, 4), seed=1, goal=None, max_steps=10)
    controller, rt = sim.controller, sim.runtime
    sent = []
    rt.broadcast = lambda targets, kind, body: sent.append((kind, body))
    # modules 0 and 1 at the bottom and the top level: at the start, then far along +y
    controller.tunnel_of = lambda mid: tunnel_of_cell(pack(0, 0, 2 * mid))
    controller.request("turn-left")
    controller.step(1)
    assert sent[-1] == (o.CHANGE_DIRECTION, (1, o.LEFT))
    rt.controller_inbox = [(0, o.ACK_CHANGE_DIRECTION, (1,)), (1, o.ACK_CHANGE_DIRECTION, (1,))]
    controller.step(2)
    assert controller.done[-1].acknowledged == 2
    controller.request("reverse")
    controller.step(3)
    assert sent[-1] == (o.REVERSE_DIRECTION, (1, 1))
    controller.tunnel_of = lambda mid: tunnel_of_cell(pack(9, 20, 2 * mid))
    rt.controller_inbox = [(0, o.ACK_REVERSE_DIRECTION, (1,))]
    controller.step(4)
    assert not controller.idle  # the top level's tunnel has not answered yet
    rt.controller_inbox = [(1, o.ACK_REVERSE_DIRECTION, (1,))]
    controller.step(5)
    assert controller.idle and controller.done[-1].acknowledged == 5


def test_a_turn_after_a_reversal_is_taken():
    """The controller takes a second turn, a reversal, and a turn after it (a turn after a
    reversal is built: tests/test_turn_after_reversal.py), numbering turns and reversals
    apart."""
    sim = Simulation(box(8, 2, 2), seed=1, goal=None, max_steps=10)
    for kind in ("turn-left", "turn-left", "reverse", "turn-right"):
        sim.controller.request(kind)
    assert [(r["request"], r["count"]) for r in sim.controller.records()] == [
        ("turn-left", 1),
        ("turn-left", 2),
        ("reverse", 1),
        ("turn-right", 3),
    ]


# -- whole runs ---------------------------------------------------------------------------------


def route_and_back(model: str, drop: float, sides, kind: str, leg: str, back: str, tmp_path):
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": list(sides)},
            "run": {"model": model, "seed": 1, "max_steps": 1500},
            "faults": {"drop": drop},
            "route": [
                {"direction": "+x", "length": 3},
                {"direction": leg, "length": 4},
                {"direction": back, "length": 4},
            ],
            "control": [
                {"request": kind, "at_distance": 2},
                {"request": "reverse", "at_distance": 7},
            ],
        }
    )
    trace = tmp_path / "back.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    return asyncio.run(sim.run()), verify_trace(trace)


@pytest.mark.parametrize("sides", [(8, 2, 2), (8, 2, 4)], ids=["8x2x2", "8x2x4"])
@pytest.mark.parametrize(("kind", "leg", "back"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_after_a_turn_a_reversal_takes_the_robot_back_along_the_new_axis(
    model, drop, kind, leg, back, sides, tmp_path
):
    """+x 3, the turn after 2 units, 4 units along the new axis, the reversal, 4 units back: every
    leg done, the way back at about the speed of the way out (at most 1.5 times its steps), both
    requests acknowledged; no violation, no deadlock, front_skew at most 1, the trace verifies."""
    outcome, summary = route_and_back(model, drop, sides, kind, leg, back, tmp_path)
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    done = [leg["done_at"] for leg in m["route"]]
    assert None not in done, m["route"]
    assert done[2] - done[1] <= 1.5 * (done[1] - done[0]), done
    assert [c["request"] for c in m["control"]] == [kind, "reverse"]
    assert all(c["acknowledged"] is not None for c in m["control"])
    assert summary["ok"] and summary["complete"] and summary["metrics_mismatch"] == [], summary


def junction_alive(sim, level: int, count: int = 1) -> bool:
    """Is turn ``count``'s old section or junction still there in the tunnel at ``level`` (an
    L-main that has not acted on that turn, its G still in the old frame, a right turn's G still
    taking the old section in)?"""
    for m in sim.runtime.modules:
        r = m.role
        if unpack(sim.world.pos[m.id])[2] // 2 != level or not isinstance(r, LMain):
            continue
        if r.turn < count or (r.turn == count and r.flags & o.JUNCTION_G):
            return True
        if isinstance(r, turn.RightG) and r.turn == count and r.gstat >= 0:
            return True
    return False


def held_run(model: str, drop: float, kind: str, sign: int, c: int, at: int):
    """The turn at step 30, the reversal at ``at``; the run, the centre of mass along the new
    axis each step, the step at which the first L-main reversed and whether a junction was
    there then, for each level."""
    holder: dict = {"first": {}, "alive_then": {}, "ys": []}

    def watch(t: int, d: float) -> None:
        sim = holder["sim"]
        world = sim.world
        holder["ys"].append(sign * sum(unpack(p)[1] for p in world.pos) / world.n)
        for m in sim.runtime.modules:
            level = unpack(world.pos[m.id])[2] // 2
            if isinstance(m.role, LMain) and m.role.rev and level not in holder["first"]:
                holder["first"][level] = t
                holder["alive_then"][level] = junction_alive(sim, level)

    sim = Simulation(
        box(8, 2, c),
        model=model,
        seed=1,
        goal=None,
        max_steps=700,
        faults=Faults(drop=drop),
        control=[(kind, 30, None), ("reverse", at, None)],
        progress=watch,
    )
    holder["sim"] = sim
    outcome = asyncio.run(sim.run())
    return sim, outcome, holder


@pytest.mark.parametrize("c", [2, 4], ids=["8x2x2", "8x2x4"])
@pytest.mark.parametrize(("kind", "sign"), [("turn-left", 1), ("turn-right", -1)])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_a_reversal_that_comes_during_the_turn_is_held_until_the_junction_is_gone(
    model, drop, kind, sign, c
):
    """The turn at step 30, the reversal asked for at steps 31, 60 and 120 (the junction just
    made, taking the old section in, or gone): no L-main reverses while a junction is there in
    its tunnel;
    afterwards each reverses exactly once, and the centre of mass comes at least 6 units back
    along the new axis within 700 steps; no violation, no deadlock, front_skew at most 1."""
    for at in (31, 60, 120):
        sim, outcome, seen = held_run(model, drop, kind, sign, c, at)
        m = outcome.metrics
        assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1, at
        assert all(r["acknowledged"] is not None for r in m["control"]), (at, m["control"])
        assert seen["first"].keys() == set(range(c // 2)), at
        assert not any(seen["alive_then"].values()), (at, seen)
        assert {r.rev for r in (x.role for x in sim.runtime.modules) if isinstance(r, LMain)} == {1}
        ys = seen["ys"]
        assert max(ys) - ys[-1] >= 6, (at, max(ys), ys[-1])


@pytest.mark.parametrize(
    ("name", "legs"), [("lroute_back", ["+x", "+y", "-y"]), ("uroute", ["+x", "+y", "-x"])]
)
def test_the_route_and_back_and_the_u_shaped_route_configs_reach_their_goals(name, legs, tmp_path):
    """configs/lroute_back.toml: 8 units along +x, a left turn, 8 along +y, a reversal, 8 back
    along -y; configs/uroute.toml: the same with a second left turn instead of the reversal, 8
    units along -x.  Goal reached, and the trace verifies."""
    s = load_scenario(CONFIGS / f"{name}.toml")
    assert [leg.direction for leg in s.route] == legs
    trace = tmp_path / f"{name}.jsonl"
    outcome = asyncio.run(s.to_simulation(trace_path=str(trace)).run())
    m = outcome.metrics
    assert m["reached"] and m["violations"] == 0 and not m["deadlock"]
    summary = verify_trace(trace)
    assert summary["ok"] and summary["complete"] and summary["metrics_mismatch"] == []


# -- a second turn ------------------------------------------------------------------------------


def test_a_second_turn_goes_from_the_new_sections_backend_to_its_front():
    """CHANGE-DIRECTION 2 after a turn: a middle L-main holds the controller's broadcast; the
    backend passes it on ahead (question-reply), a middle one passes it on, the front takes it
    as pending (its side faces the new turn: in the frame +y, side +x, a left turn is -x)."""
    middle = LMain(PY, PX, PZ, o.MIDDLE, o.initial_flags(0), initialized=True)
    middle.turn = 1
    ctx = FakeContext(touching=(PY, NY, PX, PZ))
    middle.on_tell(ctx, o.CONTROLLER_FACE, o.CHANGE_DIRECTION, (2, o.LEFT))
    assert middle.pending is None and ctx.asked == [] and ctx.to_ctl == []
    back = LMain(PY, PX, PZ, o.BACKEND, o.initial_flags(0), initialized=True)
    back.turn = 1
    bctx = FakeContext(touching=(PY, PX, PZ))
    back.on_tell(bctx, o.CONTROLLER_FACE, o.CHANGE_DIRECTION, (2, o.LEFT))
    assert bctx.asked == [(PY, o.CHANGE_DIRECTION, (2, o.LEFT, 0))] and back.pending is None
    assert middle.on_question(ctx, NY, o.CHANGE_DIRECTION, (2, o.LEFT, 0)) == ()
    assert (PY, o.CHANGE_DIRECTION, (2, o.LEFT, 0)) in ctx.asked and middle.pending is None
    front = LMain(PY, PX, PZ, o.TRUE_FRONT, o.initial_flags(0), initialized=True)
    front.turn = 1
    assert front.on_question(FakeContext(), NY, o.CHANGE_DIRECTION, (2, o.LEFT, 0)) == ()
    assert front.pending == (2, o.LEFT) and turn.turned(PY, PZ, o.LEFT) == NX
    # an old count, or one from ahead: nothing to take, nothing to pass on
    stale = LMain(PY, PX, PZ, o.TRUE_FRONT, o.initial_flags(0), initialized=True)
    stale.turn = 2
    assert stale.on_question(FakeContext(), NY, o.CHANGE_DIRECTION, (2, o.LEFT, 0)) == ()
    assert stale.pending is None
    assert front.on_question(FakeContext(), PY, o.CHANGE_DIRECTION, (2, o.LEFT, 0)) is None


U_TURNS = [("turn-left", "-x", "+x"), ("turn-right", "+x", "-x")]


@pytest.mark.parametrize("c", [2, 4], ids=["8x2x2", "8x2x4"])
@pytest.mark.parametrize(("second", "leg", "back"), U_TURNS, ids=["u", "s"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_two_turns_then_a_reversal_follow_the_route(model, drop, second, leg, back, c, tmp_path):
    """+x 3, a left turn after 2 units, +y 5, a second turn (left: a U, right: an S) after 6,
    4 units along it, a reversal, 4 units back: every leg done, every request acknowledged, no
    violation, no deadlock, front_skew at most 1, the trace verifies."""
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 2, c]},
            "run": {"model": model, "seed": 1, "max_steps": 2000},
            "faults": {"drop": drop},
            "route": [
                {"direction": "+x", "length": 3},
                {"direction": "+y", "length": 5},
                {"direction": leg, "length": 4},
                {"direction": back, "length": 4},
            ],
            "control": [
                {"request": "turn-left", "at_distance": 2},
                {"request": second, "at_distance": 6},
                {"request": "reverse", "at_distance": 12},
            ],
        }
    )
    trace = tmp_path / "u.jsonl"
    outcome = asyncio.run(s.to_simulation(trace_path=str(trace)).run())
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert None not in [leg["done_at"] for leg in m["route"]], m["route"]
    assert [r["count"] for r in m["control"]] == [1, 2, 1]
    assert all(r["acknowledged"] is not None for r in m["control"])
    summary = verify_trace(trace)
    assert summary["ok"] and summary["complete"] and summary["metrics_mismatch"] == [], summary


def second_junction_run(model: str, drop: float, c: int, at: int):
    """A left turn at step 30, another at ``at``: the run, and whether the first junction (or
    its old section) was still there when the second junction's deciding role appeared."""
    seen: dict = {"alive_then": None}

    def watch(t: int, d: float) -> None:
        sim = seen["sim"]
        if seen["alive_then"] is None and any(
            isinstance(m.role, (turn.Headless, turn.RightG)) and m.role.turn == 2
            for m in sim.runtime.modules
        ):
            seen["alive_then"] = any(junction_alive(sim, level) for level in range(c // 2))

    sim = Simulation(
        box(8, 2, c),
        model=model,
        seed=1,
        goal=None,
        max_steps=700,
        faults=Faults(drop=drop),
        control=[("turn-left", 30, None), ("turn-left", at, None)],
        progress=watch,
    )
    seen["sim"] = sim
    return sim, asyncio.run(sim.run()), seen


@pytest.mark.parametrize("c", [2, 4], ids=["8x2x2", "8x2x4"])
@pytest.mark.parametrize(("model", "drop"), MODELS, ids=IDS)
def test_a_second_turn_waits_for_the_first_junction_to_be_gone(model, drop, c):
    """The second turn asked for at steps 40 and 100 (the first junction just made, or still
    taking its old section in): its junction forms only once the first one is gone; the robot
    ends up going along -x (a U), every L-main having acted on both turns."""
    for at in (40, 100):
        sim, outcome, seen = second_junction_run(model, drop, c, at)
        m = outcome.metrics
        assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1, at
        assert all(r["acknowledged"] is not None for r in m["control"]), (at, m["control"])
        assert seen["alive_then"] is False, at
        roles = [x.role for x in sim.runtime.modules]
        assert {r.turn for r in roles if isinstance(r, LMain)} == {2}, at
        assert all(r.fwd == NX for r in roles if isinstance(r, LMain)), at


@pytest.mark.parametrize(("model", "drop"), [("serial", 0.0), ("asynchronous", 0.3)])
@pytest.mark.parametrize(
    ("third", "fwd"), [("turn-left", NY), ("reverse", PX)], ids=["three-turns", "u-and-back"]
)
def test_a_third_request_during_the_second_junction_is_held_and_then_acted_on(
    model, drop, third, fwd
):
    """Left turns at steps 30 and 100, then at 110 (the second junction forming) a third left
    turn or a reversal: every request acknowledged, no violation, no deadlock, and at the end
    every L-main faces -y (three left turns) or +x (a U, reversed)."""
    sim = Simulation(
        box(8, 2, 2),
        model=model,
        seed=1,
        goal=None,
        max_steps=1000,
        faults=Faults(drop=drop),
        control=[("turn-left", 30, None), ("turn-left", 100, None), (third, 110, None)],
    )
    outcome = asyncio.run(sim.run())
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert all(r["acknowledged"] is not None for r in m["control"]), m["control"]
    mains = [x.role for x in sim.runtime.modules if isinstance(x.role, LMain)]
    assert mains and all(r.fwd == fwd for r in mains)
    assert {r.turn for r in mains} == {3 if third != "reverse" else 2}
