"""Distance along a route (README, "Steering"): a goal of legs, travelled in order.

The simulator (``runs/route.py``) and the independent checker (``checks/goal.py``, which
``robomotion trace verify`` uses) measure a route with code of their own; here they are run on
the same steps and on real runs, and the checker catches a run that misstates its legs.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.checks.goal import ScenarioUnreadable, expectations
from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.trace import trace_hash
from robomotion_actors.runs.builders import box
from robomotion_actors.runs.checkpoint import Checkpoints, read_checkpoint, resume
from robomotion_actors.runs.route import Route
from robomotion_actors.runs.scenario import Scenario, ScenarioError, load_scenario
from robomotion_actors.transport import Faults

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
N = 10
THERE_AND_BACK = [("+x", 2), ("-x", 2)]


def checker(legs, n=N):
    scenario = {"run": {"goal": sum(length for _, length in legs)}}
    scenario["route"] = [{"direction": d, "length": length} for d, length in legs]
    return expectations(scenario, n).tracker(0, 0)


# -- the definition, step by step -----------------------------------------------------------------


def test_a_leg_is_done_where_the_centre_of_mass_has_come_its_length_and_the_next_starts_there():
    """Leg 1 (+x 2) is done at the first step the mean x reaches 2 (it overshoots to 2.5);
    leg 2 (-x 2) is measured from there, so the overshoot is walked back for nothing."""
    route = Route(THERE_AND_BACK, N, (0, 0))
    sums = [10, 19, 25, 27, 20, 10, 6, 5]  # n times the mean x, steps 1..8
    done = [route.update(t, sx, 0) for t, sx in enumerate(sums, 1)]
    assert done == [False, False, False, False, False, False, False, True]
    assert route.done_at == [3, 8]
    assert route.distance == 2 + (25 - 5) / N
    assert route.record() == [
        {"direction": "+x", "length": 2, "done_at": 3},
        {"direction": "-x", "length": 2, "done_at": 8},
    ]


def test_the_distance_along_a_route_goes_down_while_the_robot_still_moves_the_old_way():
    """After a leg is done, the robot that goes on the old way (a reversal takes time to take
    effect) has negative progress on the next leg."""
    route = Route(THERE_AND_BACK, N, (0, 0))
    route.update(1, 20, 0)
    route.update(2, 23, 0)
    assert route.leg == 1 and route.distance == pytest.approx(2 - 0.3)


@pytest.mark.parametrize(
    "legs",
    [THERE_AND_BACK, [("+x", 1), ("+y", 2), ("-x", 1)], [("-y", 3)], [("+x", 1), ("+x", 1)]],
    ids=["x-and-back", "x-y-x", "minus-y", "two-legs-one-way"],
)
def test_the_simulator_and_the_checker_agree_on_every_step(legs):
    """The same sums of coordinates, step by step, give both the same steps at which each leg
    is done, the same step the goal is reached, and the same distance at every step."""
    route = Route(legs, N, (0, 0))
    check = checker(legs)
    x = y = 0
    # a wander: along +x, then +y, -x and (twice as far) -y, with steps back and sideways
    moves = (
        [(4, 1), (5, -1), (3, 2), (-1, 0)] * 3
        + [(1, 5), (-1, 4), (0, 6), (2, -1)] * 3
        + [(-5, 1), (-4, -1), (1, 0), (-3, 1)] * 5
        + [(0, -5), (1, -4), (-1, -6), (0, 1)] * 8
    )
    for t, (dx, dy) in enumerate(moves, 1):
        x, y = x + dx, y + dy
        reached = route.reached
        now = route.update(t, x, y)
        assert check.see(t, x, y) == (now and not reached)
        assert check.distance == pytest.approx(route.distance)
        assert check.legs() == route.record()
        if now:
            break
    assert route.reached, "the walk was meant to finish every route"


# -- the scenario --------------------------------------------------------------------------------


def test_a_route_in_a_scenario_sets_the_goal_and_appears_in_the_header_only_when_given():
    """The goal of a route is the sum of its legs; a scenario without one keeps its old header."""
    plain = Scenario.from_dict({"world": {"shape": "cube", "size": 4}})
    assert "route" not in plain.header() and plain.goal == 3
    s = Scenario.from_dict(
        {
            "world": {"shape": "cube", "size": 4},
            "route": [{"direction": "+x", "length": 2}, {"direction": "-x", "length": 3}],
            "control": [{"request": "reverse", "at_distance": 2}],
        }
    )
    assert s.goal == 5 and s.legs == [("+x", 2), ("-x", 3)]
    header = s.header()
    assert header["run"]["goal"] == 5
    assert header["route"] == [{"direction": "+x", "length": 2}, {"direction": "-x", "length": 3}]


@pytest.mark.parametrize(
    "data, message",
    [
        ({"run": {"goal": 3}, "route": [{"direction": "+x", "length": 2}]}, "not both"),
        ({"route": [{"direction": "+z", "length": 2}]}, "route[0].direction"),
        ({"route": [{"direction": "+x", "length": 0}]}, "route[0].length"),
        ({"route": [{"direction": "+x", "length": 1, "speed": 2}]}, "route[0].speed"),
        ({"route": [{"direction": "+x", "length": 1}] * 65}, "route"),
    ],
    ids=["with-goal", "z-leg", "zero-length", "unknown-key", "too-many-legs"],
)
def test_a_bad_route_is_named_in_one_line(data, message):
    """Each mistake is refused with the key it is about."""
    with pytest.raises(ScenarioError) as e:
        Scenario.from_dict(data)
    assert message in str(e.value) and "\n" not in str(e.value)


def _legs(*directions):
    return [{"direction": d, "length": 2} for d in directions]


def _requests(*kinds):
    return [{"request": k, "at": 10 * (i + 1)} for i, k in enumerate(kinds)]


@pytest.mark.parametrize(
    "legs, requests, leg",
    [
        (("+x", "+y"), (), 2),
        (("+x", "+y"), ("turn-right",), 2),
        (("+x", "-x"), (), 2),
        (("-x",), (), 1),
        (("+x", "+y", "-x"), ("turn-left",), 3),
        (("+x", "-x", "-y"), ("reverse", "turn-right"), 3),
        (("+x", "+y", "+x"), ("turn-left", "reverse"), 3),
    ],
    ids=[
        "no-turn",
        "the-other-turn",
        "no-reversal",
        "first-leg-back",
        "one-turn-short",
        "reversed-then-turned-the-wrong-way",
        "reversed-is-not-back",
    ],
)
def test_a_route_that_no_request_steers_along_is_refused_naming_the_leg(legs, requests, leg):
    """A robot only goes the way it heads: +x at first, then as its requests turn it (a
    reversal the other way, a turn a quarter turn: left counter-clockwise from above). A leg
    it is never headed along could never be done: refused before the run, in one line."""
    data = {
        "world": {"shape": "box", "sides": [8, 2, 2]},
        "route": _legs(*legs),
        "control": _requests(*requests),
    }
    text = Scenario.from_dict(data).unsteered_leg()
    assert text is not None and "\n" not in text
    assert text.startswith(f"route[{leg - 1}]: leg {leg} goes {legs[leg - 1]}, but ")
    # Live requests may steer a wall-clock run: its route is not judged in advance.
    assert Scenario.from_dict({**data, "run": {"model": "wallclock"}}).unsteered_leg() is None


@pytest.mark.parametrize(
    "legs, requests",
    [
        (("+x", "+x"), ()),
        (("+x", "+y", "-x"), ("turn-left", "turn-left")),
        (("+x", "-y", "+x"), ("turn-right", "turn-left")),
        (("+x", "-x", "-y"), ("reverse", "turn-left")),
        (("+x", "+y", "-y"), ("turn-left", "reverse")),
        (("+x",), ("reverse", "reverse")),
    ],
    ids=["two-legs-one-way", "u", "s", "reversed-then-left", "turned-then-back", "back-and-on"],
)
def test_a_route_its_requests_steer_along_is_taken(legs, requests):
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [8, 2, 2]},
            "route": _legs(*legs),
            "control": _requests(*requests),
        }
    )
    assert s.unsteered_leg() is None


def test_the_checker_refuses_a_header_whose_goal_is_not_its_route():
    """A route whose lengths do not add up to the header's goal cannot be measured."""
    scenario = {"run": {"goal": 5}, "route": [{"direction": "+x", "length": 2}]}
    with pytest.raises(ScenarioUnreadable, match="not the sum"):
        expectations(scenario, N)
    with pytest.raises(ScenarioUnreadable, match="not valid"):
        expectations({"run": {"goal": 2}, "route": [{"direction": "up", "length": 2}]}, N)


# -- real runs -----------------------------------------------------------------------------------


@pytest.mark.parametrize("faults", [Faults(), Faults(drop=0.3)], ids=["no-loss", "drop-0.3"])
def test_a_robot_goes_along_x_and_back_to_the_end_of_its_route(model, faults, simulate, tmp_path):
    """A box 8 x 4 x 4, route +x 2 then -x 2, reversed once 2 units are done: both legs done in
    order, the run ends at the second, no violation or deadlock, and the trace's replay (the
    independent checker) finds the same legs, steps and distance."""
    trace = tmp_path / "route.jsonl"
    sim, outcome = simulate(
        box(8, 4, 4),
        model=model,
        seed=1,
        max_steps=600,
        faults=faults,
        route=THERE_AND_BACK,
        control=[("reverse", None, 2.0)],
        trace_path=str(trace),
    )
    m = outcome.metrics
    assert m["reached"] and not m["deadlock"] and outcome.violations == []
    assert m["goal"] == 4 and m["front_skew"] <= 1
    first, second = m["route"]
    assert first["done_at"] < second["done_at"] == m["steps"]
    assert m["control"][0]["queued"] == first["done_at"]
    summary = verify_trace(trace)
    assert summary["ok"], summary["metrics_mismatch"]
    assert summary["recomputed"]["route"] == m["route"]
    assert summary["reached_at"] == m["steps"] and summary["distance"] == m["distance"]


def test_verify_catches_a_run_that_misstates_its_route(simulate, tmp_path):
    """An end record whose leg was done at another step, or that leaves the legs out, is a
    mismatch; the honest one is ok."""
    trace = tmp_path / "route.jsonl"
    simulate(
        box(8, 4, 4),
        seed=2,
        max_steps=600,
        route=THERE_AND_BACK,
        control=[("reverse", None, 2.0)],
        trace_path=str(trace),
    )
    assert verify_trace(trace)["ok"]
    lines = trace.read_text().splitlines()
    end = json.loads(lines[-1])

    def forged(change) -> dict:
        record = json.loads(json.dumps(end))
        change(record["metrics"])
        path = tmp_path / "forged.jsonl"
        path.write_text("\n".join([*lines[:-1], json.dumps(record)]) + "\n")
        return verify_trace(path)

    def earlier(metrics) -> None:
        metrics["route"][0]["done_at"] -= 1

    moved = forged(earlier)
    assert not moved["ok"] and [x["metric"] for x in moved["metrics_mismatch"]] == ["route"]
    left_out = forged(lambda metrics: metrics.pop("route"))
    assert not left_out["ok"] and left_out["metrics_mismatch"][0]["metric"] == "route"


def test_a_route_run_stopped_between_its_legs_resumes_to_the_same_trace(tmp_path):
    """The legs done and the current leg's start are part of the checkpoint: configs/
    there_and_back.toml stopped after its first leg resumes to the bytes (and the legs) of the
    run never stopped."""
    s = load_scenario(CONFIGS / "there_and_back.toml")
    whole = tmp_path / "whole.jsonl"
    expected = asyncio.run(s.to_simulation(trace_path=whole).run())
    first_leg = expected.metrics["route"][0]["done_at"]
    assert expected.metrics["reached"] and first_leg < expected.metrics["steps"]

    stopped = tmp_path / "stopped.jsonl"
    sim = s.to_simulation(trace_path=stopped)
    sim.checkpoints = Checkpoints(tmp_path / "run.checkpoint", 10, s)
    asyncio.run(sim.run(should_stop=lambda: sim.state is not None and sim.state.t > first_leg))
    outcome = asyncio.run(resume(read_checkpoint(tmp_path / "run.checkpoint"), s).run())
    assert trace_hash(stopped) == trace_hash(whole)
    assert outcome.metrics["route"] == expected.metrics["route"]
    assert verify_trace(stopped)["ok"]


def test_robomotion_run_shows_each_leg_and_refuses_a_bad_route_in_one_line(tmp_path):
    """The summary has a row for each leg with the step it was done; a leg along z is one line
    naming the key, exit 2, no traceback."""
    runner = CliRunner()
    done = runner.invoke(app, ["run", str(CONFIGS / "there_and_back.toml")])
    assert done.exit_code == 0, done.output
    assert "leg 1: +x 3" in done.output and "leg 2: -x 3" in done.output
    assert done.output.count("done at step") == 2
    bad = tmp_path / "bad.toml"
    bad.write_text('[[route]]\ndirection = "+z"\nlength = 2\n')
    refused = runner.invoke(app, ["run", str(bad)])
    assert refused.exit_code == 2
    lines = refused.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robomotion: ") and "route[0]" in lines[0]
    unsteered = tmp_path / "unsteered.toml"
    unsteered.write_text(
        '[world]\nshape = "box"\nsides = [8, 2, 2]\n'
        '[[route]]\ndirection = "+x"\nlength = 2\n[[route]]\ndirection = "+y"\nlength = 2\n'
    )
    refused = runner.invoke(app, ["run", str(unsteered)])
    assert refused.exit_code == 2
    lines = refused.output.strip().splitlines()
    assert len(lines) == 1 and "leg 2 goes +y" in lines[0] and "[[control]]" in lines[0]
    assert lines[0].startswith(f"robomotion: {unsteered}: route[1]: ")
