"""REVERSE-DIRECTION (paper, Algorithm 5 and section 7.2) and the external controller (SPEC 6).

An L-main acts on each reversal exactly once, in counter order, and passes it on to the L-mains
ahead and behind through the question-reply layer; the controller repeats a request until an
L-main of every tunnel has acknowledged it.  In every model, with and without message loss, a
robot reversed mid-run travels back the way it came at about its forward speed, and a second
request sends it on its first way again.
"""

from __future__ import annotations

import pytest
from test_roles import FRAME, FakeContext, asks_of

from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.physics.lattice import NX, PX, PY, PZ
from robomotion_actors.roles import LMain
from robomotion_actors.roles import orders as o
from robomotion_actors.runs.builders import box, cube
from robomotion_actors.runs.controller import ControlError
from robomotion_actors.transport import Faults

CTL = o.CONTROLLER_FACE


def lmain(status: int = o.MIDDLE) -> LMain:
    return LMain(*FRAME, status, o.initial_flags(0), initialized=True)


# -- one L-main ---------------------------------------------------------------------------------


def test_an_l_main_acts_on_the_expected_reversal_and_passes_it_on():
    """REVERSE-DIRECTION 1 from behind: the direction flips, the L-children are initialised in
    the new frame, and the request goes on ahead (not back where it came from)."""
    main = lmain()
    ctx = FakeContext(touching={PX, NX, PY, PZ})
    assert main.on_question(ctx, NX, o.REVERSE_DIRECTION, (1,)) == ()
    assert main.fwd == NX and main.rev == 1
    assert asks_of(ctx, o.REVERSE_DIRECTION) == [PX]
    assert (PZ, o.INIT_LCHILD, (o.LCHILD1, o.MIDDLE, NX, PY, PZ, 1)) in ctx.asked


def test_an_l_main_acts_on_each_reversal_once():
    """The same request again (from the controller or the other neighbour) is acknowledged and
    changes nothing."""
    main = lmain()
    main.on_question(FakeContext(touching={PX, NX}), NX, o.REVERSE_DIRECTION, (1,))
    again = FakeContext(touching={PX, NX})
    assert main.on_question(again, PX, o.REVERSE_DIRECTION, (1,)) == ()
    main.on_tell(again, CTL, o.REVERSE_DIRECTION, (1,))
    assert main.fwd == NX and main.rev == 1 and again.asked == []
    assert again.to_ctl == [(o.ACK_REVERSE_DIRECTION, (1,))]


def test_an_l_main_ignores_a_reversal_beyond_the_next_from_the_controller():
    """Request 3 broadcast before 2 reached it: no acknowledgement, no change (the controller
    repeats request 2 until every tunnel has it, and only then sends 3)."""
    main = lmain()
    ctx = FakeContext(touching={PX, NX})
    main.on_tell(ctx, CTL, o.REVERSE_DIRECTION, (2,))
    assert main.fwd == PX and main.rev == 0 and ctx.to_ctl == [] and ctx.asked == []


def test_an_l_main_left_behind_catches_up_on_what_its_neighbour_acted_on():
    """REVERSE-DIRECTION 2 from a neighbouring L-main, which acted on 1 and 2, reaching one made
    before request 1 (by a late INIT-LMAIN): it acts on 1, then 2, once each (two flips)."""
    main = lmain(o.TRUE_FRONT)
    ctx = FakeContext(touching={PX, NX})
    assert main.on_question(ctx, NX, o.REVERSE_DIRECTION, (2,)) == ()
    assert main.rev == 2 and main.fwd == PX
    assert main.status == o.ALT_FRONT  # true-frontend, then backend, then alt-frontend
    assert main.on_question(ctx, NX, o.REVERSE_DIRECTION, (2,)) == () and main.rev == 2


def test_an_l_main_takes_the_next_reversal_only_once_the_last_has_been_passed_on():
    """While request 1 waits for the neighbour's answer, request 2 is not taken; once the
    neighbour has answered (or is gone), it is."""
    main = lmain()
    main.on_tell(FakeContext(touching={PX}), CTL, o.REVERSE_DIRECTION, (1,))
    busy = FakeContext(touching={PX})
    busy.asked.append((PX, o.REVERSE_DIRECTION, (1,)))  # still outstanding
    assert main.on_question(busy, PX, o.REVERSE_DIRECTION, (2,)) is None
    assert main.rev == 1
    done = FakeContext(touching={PX})
    assert main.on_question(done, PX, o.REVERSE_DIRECTION, (2,)) == ()
    assert main.rev == 2 and main.fwd == PX


@pytest.mark.parametrize(
    ("before", "after"),
    [
        (o.TRUE_FRONT, o.BACKEND),
        (o.BACKEND, o.ALT_FRONT),
        (o.BACKEND_CLEAR, o.ALT_FRONT),
        (o.MIDDLE, o.MIDDLE),
    ],
    ids=["true-frontend", "backend", "backend-clear", "middle"],
)
def test_a_reversal_swaps_frontend_and_backend(before, after):
    """Frontend and backend swap; a backend becomes an alt-frontend, which must still take the
    true-frontend status from the L-group behind it (paper, Proposition 16)."""
    main = lmain(before)
    main.on_tell(FakeContext(), CTL, o.REVERSE_DIRECTION, (1,))
    assert main.status == after


def test_a_new_alt_frontend_reversed_is_a_cleared_backend():
    """Nothing stands beyond a new alt-frontend (Proposition 13): reversed, it has nothing to
    check behind it and only waits for the L-groups above and to its right; until then it and
    its L-children are BACKEND, not BACKEND_CLEAR (the backend ahead would free them at once:
    tests/test_steer_around_turns.py)."""
    from robomotion_actors.roles import lmain as lmain_module

    main = lmain(o.ALT_FRONT)
    ctx = FakeContext(touching={PY, PZ})
    main.on_tell(ctx, CTL, o.REVERSE_DIRECTION, (1,))
    assert main.status == o.BACKEND and main.phase == lmain_module.B_CLEAR
    assert {b[1] for f, k, b in ctx.asked if k == o.INIT_LCHILD} == {o.BACKEND}


def test_questions_between_l_groups_are_answered_only_in_the_same_direction():
    """A true-frontend asked STOP-BEING-FRONTEND by an L-group that has already reversed once
    more stays silent; asked in its own direction, it gives the status up."""
    main = lmain(o.TRUE_FRONT)
    assert main.on_question(FakeContext(), PX, o.STOP_BEING_FRONTEND, (1,)) is None
    assert main.status == o.TRUE_FRONT
    assert main.on_question(FakeContext(), PX, o.STOP_BEING_FRONTEND, (0,)) == ()
    assert main.status == o.MIDDLE


def test_an_alt_frontend_does_not_give_up_a_status_it_does_not_hold():
    """Two alt-frontends after a reversal: the outer one's STOP-BEING-FRONTEND waits until the
    inner one has become the true-frontend (paper, Proposition 16)."""
    main = lmain(o.BACKEND)
    main.on_tell(FakeContext(), CTL, o.REVERSE_DIRECTION, (1,))
    assert main.status == o.ALT_FRONT
    assert main.on_question(FakeContext(), NX, o.STOP_BEING_FRONTEND, (1,)) is None


# -- whole robots -------------------------------------------------------------------------------

LOSSY = Faults(drop=0.3)


def velocity(track: list[float], start: int, end: int) -> float:
    """Mean change of the distance travelled a step, between two steps."""
    return (track[end] - track[start]) / (end - start)


def reversed_run(simulate, tmp_path, model, faults, at, steps, layout=None, **options):
    """Run with reversals requested at the given steps; the distance after every step, the
    outcome, the trace's verdict, and each L-main's reversals as it acted on them."""
    from robomotion_actors.roles import lmain as lmain_module

    acted: list[tuple[int, int]] = []
    original = lmain_module.LMain

    class Recording(original):
        # (A compiled LMain cannot be patched: every L-main of the run is a Recording one,
        # those of the layout and those that free modules become, by lmain.LMain.)
        __slots__ = ()

        def _reverse(self, ctx, count, came_from):
            acted.append((ctx._m.id, count))
            original._reverse(self, ctx, count, came_from)

    def recording(role):
        if type(role) is not original:
            return role
        copy = Recording.__new__(Recording)
        for name in original.__slots__:
            setattr(copy, name, getattr(role, name))
        return copy

    layout = layout or cube(4)
    layout.roles = [recording(r) for r in layout.roles]
    track = [0.0]
    trace = tmp_path / "reversal.jsonl"
    lmain_module.LMain = Recording
    try:
        sim, outcome = simulate(
            layout,
            model=model,
            seed=1,
            goal=None,
            max_steps=steps,
            faults=faults,
            control=[("reverse", t, None) for t in at],
            progress=lambda t, d: track.append(d),
            trace_path=str(trace),
            **options,
        )
    finally:
        lmain_module.LMain = original
    return sim, outcome, track, verify_trace(trace), acted


def check_clean(outcome, summary) -> None:
    assert outcome.violations == [] and not outcome.metrics["deadlock"]
    assert outcome.metrics["front_skew"] <= 1
    assert summary["ok"], summary


@pytest.mark.parametrize("faults", [Faults(), LOSSY], ids=["no-loss", "drop-0.3"])
def test_a_reversed_robot_goes_back_the_way_it_came_at_about_its_forward_speed(
    model, faults, simulate, tmp_path
):
    """One request at step 40: the centre of mass goes back at least 60 % as fast as it went
    forward (from step 80 on), with no violation, no deadlock, a legal trace, and each
    L-group acting on the request exactly once."""
    steps = 200 if faults is LOSSY else 150
    sim, outcome, track, summary, acted = reversed_run(
        simulate, tmp_path, model, faults, [40], steps
    )
    check_clean(outcome, summary)
    forward = velocity(track, 5, 40)
    back = velocity(track, 80, steps)
    assert forward > 0 and back < 0
    assert -back >= 0.6 * forward, (forward, back)
    assert acted and len(acted) == len(set(acted))  # nobody twice on the same request
    lmains = [m for m in sim.runtime.modules if m.role.name == "lmain"]
    assert {m.role.rev for m in lmains} == {1} and {m.role.fwd for m in lmains} == {NX}
    [record] = outcome.metrics["control"]
    assert record["acknowledged"] is not None and record["count"] == 1


@pytest.mark.parametrize("faults", [Faults(), LOSSY], ids=["no-loss", "drop-0.3"])
def test_two_reversals_send_the_robot_on_its_first_way_again(model, faults, simulate, tmp_path):
    """Requests at steps 30 and 60 (the second sent only once the first was acknowledged by
    every tunnel): every L-main acted on both, once each, and the robot travels +x again."""
    steps = 240 if faults is LOSSY else 180
    sim, outcome, track, summary, acted = reversed_run(
        simulate, tmp_path, model, faults, [30, 60], steps
    )
    check_clean(outcome, summary)
    assert velocity(track, 110, steps) > 0.6 * velocity(track, 5, 30)
    assert acted and len(acted) == len(set(acted))
    lmains = [m for m in sim.runtime.modules if m.role.name == "lmain"]
    assert {m.role.rev for m in lmains} == {2} and {m.role.fwd for m in lmains} == {PX}
    first, second = outcome.metrics["control"]
    assert first["acknowledged"] <= second["first_sent"]


def test_requests_in_quick_succession_while_l_groups_are_built_and_taken_apart(
    model, simulate, tmp_path
):
    """Three requests at steps 12, 14 and 16, while the first slices are being built at the
    front and taken apart at the back: the robot ends up reversed (odd count), cleanly."""
    sim, outcome, track, summary, acted = reversed_run(
        simulate, tmp_path, model, LOSSY, [12, 14, 16], 200
    )
    check_clean(outcome, summary)
    assert velocity(track, 100, 200) < 0
    assert acted and len(acted) == len(set(acted))


def test_a_reversal_reaching_a_fraction_of_the_modules_still_reaches_every_l_group(
    simulate, tmp_path
):
    """Broadcast reach 0.1 and controller-to-module loss 0.5: the controller repeats until a
    module of every tunnel has acknowledged; the rest hear it from their neighbours."""
    sim, outcome, track, summary, acted = reversed_run(
        simulate,
        tmp_path,
        "serial",
        Faults(controller_drop=0.5),
        [30],
        150,
        layout=box(6, 4, 4),
        controller_options={"reach": 0.1},
    )
    check_clean(outcome, summary)
    lmains = [m for m in sim.runtime.modules if m.role.name == "lmain"]
    assert {m.role.rev for m in lmains} == {1}
    assert velocity(track, 80, 150) < 0
    assert outcome.metrics["controller_dropped"] > 0
    [record] = outcome.metrics["control"]
    assert record["broadcasts"] >= 1 and record["acknowledged"] is not None


def test_the_controller_refuses_what_it_cannot_send(simulate):
    """An unknown request, or a turn of a robot more than 128 tunnels wide (the roles count lane
    ``k``'s prep in eight bits), is a clear error."""
    from robomotion_actors.runs.sim import Simulation

    sim = Simulation(box(4, 258, 2))
    with pytest.raises(ControlError, match="unknown request"):
        sim.controller.request("jump")
    for turn in ("turn-left", "turn-right"):
        with pytest.raises(ControlError, match="128 tunnels side by side"):
            sim.controller.request(turn)
    assert sim.controller.idle


# -- scenarios ----------------------------------------------------------------------------------


def test_a_scenario_schedules_requests_at_a_step_or_a_distance():
    """``[[control]]`` entries: ``at`` a step or ``at_distance`` travelled; the controller's
    reach and repeat interval in ``[controller]``."""
    from robomotion_actors.runs.scenario import Scenario

    s = Scenario.from_dict(
        {
            "world": {"size": 4},
            "controller": {"reach": 0.5, "repeat_every": 3},
            "control": [{"request": "reverse", "at": 20}, {"request": "reverse", "at_distance": 1}],
        }
    )
    sim = s.to_simulation()
    assert sim.control == [("reverse", 20, None), ("reverse", None, 1.0)]
    assert (sim.controller.reach, sim.controller.repeat_every) == (0.5, 3)


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"request": "reverse"}, 'exactly one of "at"'),
        ({"request": "reverse", "at": 3, "at_distance": 1.0}, 'exactly one of "at"'),
        ({"request": "jump", "at": 3}, "must be one of"),
        ({"request": "reverse", "at": 0}, "must be an integer >= 1"),
        ({"request": "reverse", "at": 3, "when": 1}, "unknown key"),
    ],
)
def test_a_bad_control_entry_is_named_in_one_line(entry, message):
    """Every problem of a ``[[control]]`` entry is a ScenarioError naming ``control[0]``."""
    from robomotion_actors.runs.scenario import Scenario, ScenarioError

    with pytest.raises(ScenarioError, match=r"control\[0\]") as info:
        Scenario.from_dict({"control": [entry]})
    assert message in str(info.value) and "\n" not in str(info.value)


def test_a_request_at_a_distance_goes_out_once_the_robot_has_travelled_it(simulate):
    """``at_distance = 1.5``: the request is queued at the first step with distance >= 1.5."""
    track = [0.0]
    _, outcome = simulate(
        cube(4),
        seed=1,
        goal=None,
        max_steps=60,
        control=[("reverse", None, 1.5)],
        progress=lambda t, d: track.append(d),
    )
    [record] = outcome.metrics["control"]
    first = next(t for t, d in enumerate(track) if d >= 1.5)
    assert record["queued"] == first and record["first_sent"] == first


def test_the_figures_of_a_reversal_are_measured_from_the_run():
    """The measurement behind the README's figures: on a small cube every L-main reversed within
    a few steps of the request, the centre of mass turned, and the run stayed clean."""
    from robomotion_actors.runs.steering import reversal_effect

    f = reversal_effect(4, at=30, after=90, reach=0.2)
    assert f["violations"] == 0 and not f["deadlock"] and f["front_skew"] <= 1
    assert 1 <= f["acknowledged"] <= f["all_reversed"] <= 20
    assert 0 <= f["turned"] <= 20 and f["backward_speed"] > 0.6 * f["forward_speed"]
    assert f["full_effect"] < 60


def test_a_run_of_the_reversal_sweep_passes_and_says_why_it_would_not():
    """One run of ``python -m robomotion_actors.runs.steering --sweep``: three requests in quick
    succession under message loss, controller loss and a broadcast reach of 0.3."""
    from robomotion_actors.runs.steering import sweep_run

    r = sweep_run(4, 1, "controller", "burst", "serial")
    assert r["ok"], r
    assert r["violations"] == 0 and not r["deadlock"] and r["last_60_steps"] >= 0.5


def test_a_reversed_run_gives_the_same_trace_for_the_same_seed(model, simulate, tmp_path):
    """SPEC 4: with requests, message loss, controller loss and a broadcast reach of 0.5, two
    runs of the same seed write the same trace, byte for byte."""
    traces = []
    for k in range(2):
        path = tmp_path / f"run{k}.jsonl"
        simulate(
            cube(4), model=model, seed=5, goal=None, max_steps=120,
            faults=Faults(drop=0.3, controller_drop=0.5), control=[("reverse", 20, None)],
            controller_options={"reach": 0.5}, trace_path=str(path),
        )  # fmt: skip
        traces.append(path.read_bytes())
    assert traces[0] == traces[1]
