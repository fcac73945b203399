"""CHANGE-DIRECTION, stage (a): a robot one tunnel wide (box a x 2 x 2) turns left and right
(roles/turn.py, docs/turns.md); stage (b), first step: two stacked tunnels (box a x 2 x 4).

Whole runs in every execution model, with and without message loss: the junction forms through
the roles, the old section is taken apart through it, and the robot goes on along +y; every move
is checked by the authority and the monitors, and the trace by ``robomotion trace verify``.
"""

from __future__ import annotations

import asyncio
import itertools

import pytest
from test_roles import FakeContext

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, NY, NZ, PX, PY, PZ, unpack
from robomotion_actors.roles import Free, LChild, LMain, turn
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.builders import box
from robomotion_actors.runs.scenario import Scenario, ScenarioError
from robomotion_actors.transport import Faults

NONE, DROP = {}, {"drop": 0.3}
EVERY = {"drop": 0.3, "duplicate": 0.1, "delay_max": 3, "skip_turn": 0.2, "move_delay_max": 3}
MODELS = [
    ("serial", NONE),
    ("serial", DROP),
    ("serial", EVERY),
    ("synchronous", NONE),
    ("synchronous", DROP),
    ("asynchronous", NONE),
    ("asynchronous", DROP),
    ("asynchronous", {"drop": 0.3, "controller_drop": 0.5}),
]
IDS = [
    "serial",
    "serial-drop-0.3",
    "serial-every-fault",
    "synchronous",
    "synchronous-drop-0.3",
    "asynchronous",
    "asynchronous-drop-0.3",
    "asynchronous-drop-0.3-controller-drop-0.5",
]


def test_left_and_right_are_seen_facing_forward_with_up_up():
    """Facing +x with +z up, left is +y and right -y; facing -x (after a reversal), left is -y."""
    assert turn.turned(PX, PZ, o.LEFT) == PY
    assert turn.turned(PX, PZ, o.RIGHT) == NY
    assert turn.turned(NX, PZ, o.LEFT) == NY


# -- the junction's roles, one at a time ---------------------------------------------------------


def test_a_true_frontend_asked_to_stop_by_a_turning_alt_frontend_holds_its_path_module():
    """STOP-BEING-FRONTEND with a turn in its body: the L-main becomes a middle L-group whose
    L-child-1 is told TURN-HOLD (never MIDDLE: its path module would push the next one out), and
    BECOME-HEADLESS is answered only once the L-child-1 answered."""
    main = LMain(PX, PY, PZ, o.TRUE_FRONT, o.initial_flags(0), initialized=True)
    ctx = FakeContext(touching=(PX, PY, PZ))
    assert main.on_question(ctx, PX, o.STOP_BEING_FRONTEND, (1, o.LEFT, 0)) == ()
    assert main.status == o.MIDDLE and main.phase == turn.J_HOLD
    inits = {face: body[1] for face, kind, body in ctx.asked if kind == o.INIT_LCHILD}
    assert inits == {PZ: o.TURN_HOLD, PY: o.MIDDLE}
    assert main.on_question(ctx, PX, o.BECOME_HEADLESS, (1, o.LEFT, 0)) is None
    main.on_reply(ctx, PZ, o.INIT_LCHILD, ())
    main.on_reply(ctx, PY, o.INIT_LCHILD, ())
    assert main.on_question(ctx, PX, o.BECOME_HEADLESS, (1, o.LEFT, 0)) == (1,)
    # without the turn in the body, the old way: a middle L-group, and no hold
    plain = LMain(PX, PY, PZ, o.TRUE_FRONT, o.initial_flags(0), initialized=True)
    assert plain.on_question(FakeContext(), PX, o.STOP_BEING_FRONTEND, (0,)) == ()
    assert plain.phase == 0
    assert plain.on_question(FakeContext(), PX, o.BECOME_HEADLESS, (1, o.LEFT, 0)) == (0,)


def test_a_free_module_on_its_way_out_answers_hold_only_once_its_move_is_over():
    """HOLD is answered by a module that stays where it is: one whose push is under way is not
    the one that will stay in the path space."""
    free = Free(o.FORWARD, PX, PY, PZ)
    free.moving = True
    hold = o.order(o.HOLD, PX, PY, PZ)
    assert free.on_question(FakeContext(), NY, o.MOVE_DIRECTION, hold) is None
    free.moving = False
    assert free.on_question(FakeContext(), NY, o.MOVE_DIRECTION, hold) == ()
    assert free.order == o.HOLD
    assert free.on_question(FakeContext(touching=(PX,)), NX, o.PUSH_REQUEST, ()) is None


@pytest.mark.parametrize(
    ("order", "clear", "how"),
    [
        (o.FORWARD, 0, "pull"),  # the old flow: pulled in, it takes the place
        (o.WAIT_PULL, 1, "slide"),  # the backend's path module: it waits for a follower
        (o.FORWARD_PULL, 0, "slide"),  # somebody behind it: it would be cut off
        (o.FORWARD_PULL, 1, "pull"),
        (o.NONE, 1, None),  # no order yet: asked again
    ],
)
def test_the_temporary_child_pulls_only_a_module_nobody_hangs_on(order, clear, how):
    """The temporary child asks the module behind it (JUNCTION) for its order and whether
    anybody is behind it, and pulls it into the corner, slides on alone, or waits."""
    child = turn.TempChild(o.TRUE_FRONT, PY, PX, PZ, 0, NX)
    ctx = FakeContext(touching=(NX, NZ))
    child.on_tick(ctx)
    assert (NX, o.JUNCTION, (turn.J_PULL, PX)) in ctx.asked
    free = Free(order, PX, PY, PZ)
    answer = free.on_question(FakeContext(touching=() if clear else (NX,)), PX, o.JUNCTION,
                              (turn.J_PULL, PX))  # fmt: skip
    assert answer == (0, order, clear)
    child.on_reply(ctx, NX, o.JUNCTION, answer)
    assert ctx.moves == ([] if how is None else [(PX, how)])


def test_neither_temporary_child_moves_while_a_free_module_hangs_on_it_ahead():
    """A module pushed out hangs on the PUSHER's child until it has gone on; one ahead of the
    PULLER's child holds it until it is an L-group module (answers JUNCTION with 1)."""
    pusher = turn.Pusher(PY, PX, PZ, 0, 1)
    pusher.away = True
    ctx = FakeContext(touching=(PY,))
    pusher.on_tick(ctx)
    assert ctx.moves == []
    pusher.on_tick(ctx := FakeContext())
    assert ctx.moves == [(NY, "slide")]
    child = turn.TempChild(o.TRUE_FRONT, PY, PX, PZ, 0, NX)
    ctx = FakeContext(touching=(NX, PY, NZ))
    child.on_tick(ctx)
    assert (PY, o.JUNCTION, (turn.J_AHEAD,)) in ctx.asked
    assert not any(k == o.JUNCTION and f == NX for f, k, _ in ctx.asked)
    child.on_reply(ctx, PY, o.JUNCTION, (1,))  # an L-child: held by its L-main
    child.on_tick(ctx)
    assert any(k == o.JUNCTION and f == NX for f, k, _ in ctx.asked)


TURNS = [("turn-left", "+y"), ("turn-right", "-y")]


def l_route(model: str, faults: dict, tmp_path, request: str = "turn-left", leg: str = "+y"):
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 2, 2]},
            "run": {"model": model, "seed": 1, "max_steps": 1500},
            "faults": faults,
            "route": [{"direction": "+x", "length": 3}, {"direction": leg, "length": 4}],
            "control": [{"request": request, "at_distance": 2}],
        }
    )
    trace = tmp_path / "turn.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    return sim, asyncio.run(sim.run()), verify_trace(trace)


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), MODELS, ids=IDS)
def test_a_robot_one_tunnel_wide_turns_and_reaches_the_end_of_an_l_shaped_route(
    model, faults, kind, leg, tmp_path
):
    """A route of 3 units along +x, then 4 along +y (left) or -y (right), the turn requested
    after 2 units: the request is acknowledged, both legs are done (the centre of mass came 4
    units along the new axis after the turn), with no violation, no deadlock, and the trace
    passes verify."""
    sim, outcome, summary = l_route(model, faults, tmp_path, kind, leg)
    m = outcome.metrics
    assert outcome.violations == [] and not m["deadlock"]
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]
    [record] = m["control"]
    assert record["request"] == kind and record["acknowledged"] is not None
    assert summary["ok"] and summary["metrics_mismatch"] == [], summary


@pytest.mark.parametrize(("kind", "sign"), [("turn-left", 1), ("turn-right", -1)])
@pytest.mark.parametrize("model", ["serial", "asynchronous"])
def test_the_turn_lands_cleanly_wherever_the_front_is_when_the_request_comes(model, kind, sign):
    """Seeds 1, 3 and 5, requests at steps 5, 27 and 49 (the front in other phases of its
    assembly, the old section's backend at other slices), without loss and with drop 0.3:
    every run acknowledged, no violation,
    no deadlock, and the centre of mass at least 8 units along the new axis after 500 steps.
    (Among these, serial seed 3 at 49 with drop 0.3 once cut a module off turning left: the
    temporary child pulled the backend's path module while a module was stepping in behind it;
    and serial seed 5 at 5 without loss stopped turning right: a module that came into the
    temporary child's place while the PULLER had something else to do was never made the
    temporary child.)"""
    from robomotion_actors.runs.sim import Simulation

    for seed, at, drop in itertools.product((1, 3, 5), (5, 27, 49), (0.0, 0.3)):
        sim = Simulation(
            box(8, 2, 2),
            model=model,
            seed=seed,
            goal=None,
            max_steps=500,
            faults=Faults(drop=drop),
            control=[(kind, at, None)],
        )
        outcome = asyncio.run(sim.run())
        world = sim.runtime.world
        y = sign * sum(unpack(world.pos[i])[1] for i in range(world.n)) / world.n
        assert outcome.violations == [] and not outcome.metrics["deadlock"], (seed, at, drop)
        assert outcome.metrics["control"][0]["acknowledged"] is not None, (seed, at, drop)
        assert y >= 8, (seed, at, drop, y)


@pytest.mark.parametrize(("kind", "new"), [("turn-left", PY), ("turn-right", NY)])
def test_after_the_turn_the_old_section_is_gone_and_the_robot_travels_the_new_way(kind, new):
    """Serial, the turn at step 30, 400 steps: the centre of mass stops going along x and goes
    along +y (left) or -y (right); every module is an ordinary L-group module or free, in the new
    frame (no junction role left), and every L-main acknowledged the one turn."""
    sign = 1 if new == PY else -1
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
        control=[(kind, 30, None)],
        progress=centre,
    )
    holder["sim"] = sim
    outcome = asyncio.run(sim.run())
    assert outcome.violations == [] and not outcome.metrics["deadlock"]
    (x0, _), (x1, y1), (x2, y2) = sums[0], sums[299], sums[399]
    assert x1 > x0 + 1 and abs(x2 - x1) < 0.05  # went along +x, then no more
    assert sign * (y2 - y1) > 5  # along the new axis at about a unit every 10 steps
    roles = [m.role for m in sim.runtime.modules]
    assert {type(r) for r in roles} <= {LMain, turn.LChild1, turn.LChild2, turn.Free}
    assert all(r.fwd == new for r in roles if isinstance(r, (LMain, LChild)))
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
        (
            {
                "world": {"shape": "box", "sides": [8, 258, 2]},
                "control": [{"request": "turn-left", "at": 3}],
            },
            "128 tunnels side by side",
        ),
        (
            {
                "world": {"shape": "box", "sides": [8, 258, 4]},
                "control": [{"request": "turn-right", "at": 3}],
            },
            "128 tunnels side by side",
        ),
    ],
    ids=["129-side-by-side", "129-by-two"],
)
def test_what_turns_cannot_do_yet_is_refused_in_one_line(data, message):
    """Turns are built for a robot of up to a hundred and twenty-eight tunnels side by side (the
    roles count lane ``k``'s prep in eight bits; what may come before or after them:
    tests/test_turn_after_reversal.py and the others): more is a one-line ScenarioError, not a
    run that never turns."""
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data)
    assert message in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("sides", "words"),
    [((4, 16, 2), None), ((4, 32, 2), None), ((6, 24, 2), None), ((8, 24, 2), None),
     ((4, 8, 2), None), ((6, 16, 2), None), ((4, 2, 16), None), ((4, 6, 4), None),
     ((4, 8, 4), None), ((4, 8, 8), None), ((8, 16, 4), None), ((4, 10, 4), "six"),
     ((4, 16, 4), "eight"), ((4, 24, 4), "12"), ((6, 24, 4), "12")],
    ids=["4x16x2", "4x32x2", "6x24x2", "8x24x2", "4x8x2", "6x16x2", "4x2x16", "4x6x4", "4x8x4",
         "4x8x8", "8x16x4", "4x10x4", "4x16x4", "4x24x4", "6x24x4"],
)  # fmt: skip
def test_a_robot_two_or_more_high_turns_only_if_as_long_as_its_tunnels_side_by_side(sides, words):
    """A right turn of twelve by two tunnels four and six slices long (boxes 4 x 24 x 4,
    6 x 24 x 4) stopped (docs/turns.md, "Swept again: stacked tunnels around a turn, and short
    robots"); lines of up to sixteen side by side four and six long, and four by two and four
    by four four long, ran clean.  So the scenario, and the live controller (which knows the
    slices of its robot from the start layout), refuse a turn of a robot two or more high
    shorter than its tunnels side by side (rounded up to even), in one line; a line turns at
    any length, and so does any robot up to four side by side."""
    from robomotion_actors.runs.controller import ControlError
    from robomotion_actors.runs.sim import Simulation

    data = {"world": {"shape": "box", "sides": list(sides)}}
    for request in ("turn-left", "turn-right"):
        control = {"control": [{"request": request, "at": 3}]}
        if words:
            with pytest.raises(ScenarioError) as info:
                Scenario.from_dict({**data, **control})
            message = str(info.value)
            assert f"at least {words} slices long" in message and "\n" not in message
        else:
            Scenario.from_dict({**data, **control})
    controller = Simulation(box(*sides), seed=1, goal=None, max_steps=10).controller
    assert controller.length == sides[0]
    if words:
        with pytest.raises(ControlError, match=f"at least {words} slices long"):
            controller.request("turn-right")
    else:
        controller.request("turn-right")
    controller = Simulation(box(*sides), seed=1, goal=None, max_steps=10).controller
    controller.request("reverse")  # a reversal: any length


def test_a_line_shorter_than_its_tunnels_side_by_side_takes_any_request_around_its_turn():
    """A second turn of six side by side four slices long (boxes 4 x 12 x 2, 4 x 12 x 4) and of
    eight six long (6 x 16 x 2) had stopped, the lanes' ends more than a section apart; with the
    prep across handed on they ran clean (docs/turns.md, "After the merge of both").  So a line
    (one tunnel high) takes any request around its turn at any length; a robot two or more
    high shorter than its tunnels side by side is refused the turn itself (the test above),
    and so a request around it, by the scenario and the live controller, in one line."""
    from robomotion_actors.runs.controller import ControlError
    from robomotion_actors.runs.sim import Simulation

    def scenario(sides, requests):
        control = [{"request": r, "at": 3 + 30 * i} for i, r in enumerate(requests)]
        return Scenario.from_dict({"world": {"shape": "box", "sides": sides}, "control": control})

    around = (["turn-left", "reverse"], ["turn-right", "turn-left"], ["reverse", "turn-left"])
    for requests in around:
        for sides in ([4, 8, 4], [6, 12, 2], [4, 12, 2], [6, 16, 2], [4, 16, 2]):
            scenario(sides, requests)
    with pytest.raises(ScenarioError) as info:
        scenario([4, 12, 4], ["reverse", "turn-left"])
    message = str(info.value)
    assert "a request around a turn" in message and "at least six slices long" in message
    assert "\n" not in message
    controller = Simulation(box(4, 12, 2), seed=1, goal=None, max_steps=10).controller
    for kind in ("turn-left", "reverse", "turn-right"):
        controller.request(kind)
    controller = Simulation(box(4, 12, 4), seed=1, goal=None, max_steps=10).controller
    controller.request("reverse")
    with pytest.raises(ControlError, match="a request around a turn .* at least six slices long"):
        controller.request("turn-left")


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


# -- stage (b), first step: two tunnels stacked (box a x 2 x 4) -----------------------------------

STACKED_MODELS = [m for m in MODELS if m[1] in (NONE, DROP)]
STACKED_IDS = [i for m, i in zip(MODELS, IDS, strict=True) if m[1] in (NONE, DROP)]


def stacked_route(model: str, faults: dict, tmp_path, request: str, leg: str, length: int = 4):
    """The L-shaped route of a box 8 x 2 x 4; also where each level's deciding L-main stood
    (a :class:`turn.Headless` or :class:`turn.RightG` role, read from the run each step)."""
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 2, 4]},
            "run": {"model": model, "seed": 1, "max_steps": 1500},
            "faults": faults,
            "route": [{"direction": "+x", "length": 3}, {"direction": leg, "length": length}],
            "control": [{"request": request, "at_distance": 2}],
        }
    )
    trace = tmp_path / "stacked.jsonl"
    sim = s.to_simulation(trace_path=str(trace))
    deciders: dict[int, tuple] = {}

    def watch() -> bool:
        for m in sim.runtime.modules:
            if isinstance(m.role, (turn.Headless, turn.RightG)) and m.id not in deciders:
                deciders[m.id] = unpack(sim.world.pos[m.id])
        return False

    outcome = asyncio.run(sim.run(should_stop=watch))
    return sim, outcome, verify_trace(trace), sorted(deciders.values())


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), STACKED_MODELS, ids=STACKED_IDS)
def test_two_stacked_tunnels_turn_at_the_bottom_ones_slice_and_reach_the_end_of_the_route(
    model, faults, kind, leg, tmp_path
):
    """Box 8 x 2 x 4, +x 3 then 4 along the new axis: the bottom tunnel decides and tells the
    one above (J_LEVEL), both junctions form at the same slice, the robot reaches its goal with
    its two tunnels still stacked; no violation, no deadlock, the trace verifies."""
    sim, outcome, summary, deciders = stacked_route(model, faults, tmp_path, kind, leg)
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and m["front_skew"] <= 1
    assert [leg["done_at"] is not None for leg in m["route"]] == [True, True]
    assert m["control"][0]["acknowledged"] is not None
    assert summary["ok"] and summary["complete"]
    # one decider per level (left: Y; right: Y and R0), the levels at the same slices
    bottom = [c for c in deciders if c[2] == 0]
    assert bottom and [(x, y, 2) for x, y, _ in bottom] == [c for c in deciders if c[2] == 2]
    assert len(deciders) == 2 * len(bottom)
    # the new section's cross-section is x in {X+1, X+2}, both levels (what is left of the old
    # section, behind it, is gone once the robot has gone further: the test below)
    cells = [unpack(c) for c in sim.world.pos]
    x = max(c[0] for c in bottom)
    assert all(c[0] < x - 1 or c[0] in (x - 1, x) for c in cells)
    assert {(c[0], c[2]) for c in cells if c[0] >= x - 1} == {
        (a, z) for a in (x - 1, x) for z in range(4)
    }


@pytest.mark.parametrize(("kind", "leg"), TURNS, ids=["left", "right"])
@pytest.mark.parametrize(("model", "faults"), STACKED_MODELS, ids=STACKED_IDS)
def test_after_the_turn_two_stacked_tunnels_travel_the_new_way_still_stacked(
    model, faults, kind, leg, tmp_path
):
    """8 units along the new axis: the old section is gone, every module is in the new
    section's cross-section (x in {X+1, X+2}, z in 0..3), on the new side of the junction."""
    sim, outcome, summary, deciders = stacked_route(model, faults, tmp_path, kind, leg, 8)
    m = outcome.metrics
    assert m["violations"] == 0 and not m["deadlock"] and summary["ok"]
    assert m["route"][1]["done_at"] is not None
    x = max(c[0] for c in deciders)
    cells = [unpack(c) for c in sim.world.pos]
    assert {(c[0], c[2]) for c in cells} == {(a, z) for a in (x - 1, x) for z in range(4)}
    ys = [c[1] for c in cells]
    assert min(ys) >= 0 if kind == "turn-left" else max(ys) <= 1


def test_the_level_above_turns_only_where_the_bottom_tells_it_to():
    """An alt-frontend above (HAS_BELOW) agrees to J_LEVEL only while it has not asked to take
    the front; one that has passed the slice says no; with the turn it waits for the bottom's
    word before it asks STOP-BEING-FRONTEND."""
    flags = o.initial_flags(o.HAS_BELOW)
    upper = LMain(PX, PY, PZ, o.ALT_FRONT, flags, initialized=True)
    ctx = FakeContext(touching=(PX, PY, PZ, NZ))
    assert upper.on_question(ctx, NZ, o.JUNCTION, (turn.J_LEVEL, 1, o.LEFT, 0)) == (1,)
    assert upper.pending == (1, o.LEFT) and upper.phase == turn.T_AGREED
    passed = LMain(PX, PY, PZ, o.TRUE_FRONT, flags, initialized=True)
    assert passed.on_question(ctx, NZ, o.JUNCTION, (turn.J_LEVEL, 1, o.LEFT, 0)) == (0,)
    assert passed.pending is None
    # told the turn by the controller, it asks the L-child-1 below and waits
    waiting = LMain(PX, PY, PZ, o.ALT_FRONT, flags, initialized=True)
    waiting.pending = (1, o.LEFT)
    wctx = FakeContext(touching=(PX, PY, PZ, NZ))
    waiting.on_tick(wctx)
    assert [(f, k) for f, k, _ in wctx.asked] == [(NZ, o.JUNCTION)]
    # the L-group below has passed this slice: it gives up the front without the turn
    waiting.on_reply(wctx, NZ, o.JUNCTION, (1, o.TRUE_FRONT))
    assert waiting.phase == turn.T_PASS
    waiting.on_tick(wctx)
    assert [b for f, k, b in wctx.asked if k == o.STOP_BEING_FRONTEND] == [(0,)]


def test_the_controller_takes_a_live_request_after_a_turn_of_side_by_side_tunnels():
    """Live (robomotion control): a second turn or a reversal after a turn of two tunnels side by
    side is queued (tests/test_steer_after_wide_turn.py runs them), and a turn after that
    reversal (tests/test_turn_after_reversal.py), as one tunnel wide; a robot two by two turns
    (tests/test_turns_2x2.py), after a reversal too, reverses after a turn
    (tests/test_steer_after_2x2_turn.py) and turns a second time, and so do three stacked
    tunnels (tests/test_steer_around_turns.py), and any robot up to six by six, four stacked and
    six side by side among them, and any number side by side one or two high (seven, eight and
    nine among them: tests/test_steer_around_wide_turns.py), and any number stacked up to six side
    by side (seven stacked among them); not eight by four nor seven by three, which turn but
    are refused any request around the turn, in one line."""
    from robomotion_actors.runs.controller import ControlError
    from robomotion_actors.runs.sim import Simulation

    wide = Simulation(box(8, 4, 2), seed=1, goal=None, max_steps=10).controller
    for kind in ("turn-left", "turn-left", "reverse", "turn-right"):
        wide.request(kind)
    assert [r["request"] for r in wide.records()] == [
        "turn-left",
        "turn-left",
        "reverse",
        "turn-right",
    ]
    # two by two and three stacked: any request around a turn (tests/test_steer_around_turns.py)
    for sides in ((8, 4, 4), (8, 2, 6)):
        ctl = Simulation(box(*sides), seed=1, goal=None, max_steps=10).controller
        for kind in ("reverse", "turn-left", "reverse", "turn-right", "turn-left"):
            ctl.request(kind)
        assert [r["request"] for r in ctl.records()][-2:] == ["turn-right", "turn-left"]
        for control in (["turn-left", "reverse"], ["reverse", "turn-right", "turn-left"]):
            Scenario.from_dict(
                {
                    "world": {"shape": "box", "sides": list(sides)},
                    "control": [{"request": r, "at": 5 + 10 * i} for i, r in enumerate(control)],
                }
            )
    # four stacked and five side by side (up to five by five): any request around a turn too
    # (tests/test_steer_around_turns.py); six by two turns, with no other request (not swept)
    for sides in ((8, 2, 8), (8, 10, 2)):
        ctl = Simulation(box(*sides), seed=1, goal=None, max_steps=10).controller
        for kind in ("turn-left", "reverse", "reverse", "turn-right"):
            ctl.request(kind)
        ctl = Simulation(box(*sides), seed=1, goal=None, max_steps=10).controller
        for kind in ("reverse", "turn-left", "turn-left"):
            ctl.request(kind)
    six = Simulation(box(8, 12, 4), seed=1, goal=None, max_steps=10).controller
    for kind in ("turn-left", "reverse", "turn-left", "reverse", "turn-right"):
        six.request(kind)  # six by two: any request around its turn
    # seven or more side by side: any request around the turn too (the prep across handed on:
    # tests/test_steer_around_wide_turns.py)
    for sides in ((8, 14, 2), (8, 14, 4), (8, 16, 2), (10, 18, 2)):
        ctl = Simulation(box(*sides), seed=1, goal=None, max_steps=10).controller
        for kind in ("turn-left", "reverse", "turn-left", "reverse", "turn-right"):
            ctl.request(kind)
        ctl = Simulation(box(*sides), seed=1, goal=None, max_steps=10).controller
        for kind in ("reverse", "turn-right"):
            ctl.request(kind)
    wider = Simulation(box(8, 16, 8), seed=1, goal=None, max_steps=10).controller
    wider.request("turn-left")  # eight by four: a turn alone
    with pytest.raises(ControlError, match="any number side by side up to two high, only"):
        wider.request("reverse")
    tall = Simulation(box(8, 2, 14), seed=1, goal=None, max_steps=10).controller
    for kind in ("turn-left", "reverse", "reverse", "turn-left"):
        tall.request(kind)  # seven stacked: any request around its turn (any number stacked)
    seven = Simulation(box(8, 14, 6), seed=1, goal=None, max_steps=10).controller
    seven.request("turn-left")  # seven by three: a turn alone
    with pytest.raises(ControlError, match="a request after a turn is built"):
        seven.request("reverse")
    seven = Simulation(box(8, 14, 6), seed=1, goal=None, max_steps=10).controller
    seven.request("reverse")
    with pytest.raises(ControlError, match="a turn after a reversal is built"):
        seven.request("turn-left")
    # (The routes sweep's --unbuilt: a controller told to send what it would refuse, to try it.)
    tried = Simulation(
        box(8, 12, 4), seed=1, goal=None, max_steps=10, controller_options={"unbuilt": True}
    ).controller
    for kind in ("reverse", "turn-left", "turn-left"):
        tried.request(kind)
    assert [r["request"] for r in tried.records()] == ["reverse", "turn-left", "turn-left"]
    with pytest.raises(ControlError, match="up to 128 tunnels side by side"):
        Simulation(box(4, 258, 2), seed=1, goal=None, max_steps=10).controller.request("turn-left")
    alone = Simulation(box(8, 2, 2), seed=1, goal=None, max_steps=10).controller
    alone.request("turn-left")
    alone.request("reverse")
