"""Scenario files: the schema, its error messages and the simulation a scenario builds."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from robomotion_actors.runs.scenario import FaultsConfig, Scenario, ScenarioError, load_scenario
from robomotion_actors.transport import Faults


def error_of(data: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data, "s.toml")
    return str(info.value)


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --- defaults ----------------------------------------------------------------------------------


def test_the_default_scenario_is_a_serial_cube_of_side_6_with_monitors_every_step() -> None:
    """Scenario.default() is the cube of side 6, serial model, seed 1, checked every step."""
    s = Scenario.default()
    assert (s.world.shape, s.world.size, s.world.sides) == ("cube", 6, None)
    assert (s.run.model, s.run.seed, s.run.monitor_every) == ("serial", 1, 1)
    assert s.goal == 5
    assert s.faults.to_faults() == Faults()


def test_an_empty_file_is_the_default_world_named_after_the_file(tmp_path: Path) -> None:
    """Every key has a default; a file without a name takes its file's stem."""
    s = load_scenario(write(tmp_path, "", "empty.toml"))
    assert s.name == "empty"
    assert s.world == Scenario.default().world
    assert s.run == Scenario.default().run


def test_the_goal_defaults_to_the_length_along_x_minus_one() -> None:
    """D = s - 1 for a cube, a - 1 for a box a x b x c; an explicit goal wins."""
    assert Scenario.from_dict({"world": {"size": 10}}).goal == 9
    assert Scenario.from_dict({"world": {"shape": "box", "sides": [8, 4, 6]}}).goal == 7
    assert Scenario.from_dict({"world": {"size": 4}, "run": {"goal": 1}}).goal == 1


def test_the_faults_table_has_exactly_the_fields_of_the_transport_faults() -> None:
    """[faults] accepts every Faults field, with the same defaults, and nothing else."""
    faults = {f.name: f.default for f in dataclasses.fields(Faults)}
    assert {name: f.default for name, f in FaultsConfig.model_fields.items()} == faults


# --- validation messages -----------------------------------------------------------------------


@pytest.mark.parametrize("key", ["drop", "controller_drop", "duplicate", "skip_turn", "pause"])
@pytest.mark.parametrize("value", [-0.1, 1.5])
def test_a_probability_outside_0_and_1_is_rejected_naming_the_key(key: str, value: float) -> None:
    """Probabilities must lie in [0, 1]; the message names the dotted key and the value."""
    assert error_of({"faults": {key: value}}) == (
        f"s.toml: faults.{key}: must be between 0 and 1, got {value}"
    )


@pytest.mark.parametrize("size", [5, 2, 0, -4])
def test_a_cube_side_that_is_odd_or_below_4_is_rejected(size: int) -> None:
    """A Robomotion cube needs an even side of at least 4."""
    assert error_of({"world": {"size": size}}) == (
        f"s.toml: world.size: must be an even number >= 4, got {size}"
    )


def test_a_box_side_that_is_odd_is_rejected_naming_which_side() -> None:
    """Box sides are even; the length along x is at least 4, width and height at least 2."""
    msg = error_of({"world": {"shape": "box", "sides": [4, 3, 2]}})
    assert msg == "s.toml: world.sides: the box width must be an even number >= 2, got 3"
    msg = error_of({"world": {"shape": "box", "sides": [2, 2, 2]}})
    assert "world.sides: the box length must be an even number >= 4, got 2" in msg
    assert "world.sides: must be [length, width, height]" in error_of(
        {"world": {"shape": "box", "sides": [4, 4]}}
    )


def test_size_and_sides_must_match_the_shape() -> None:
    """A cube takes size, a box takes sides; mixing them is an error about the world."""
    assert 'shape = "box" needs "sides' in error_of({"world": {"shape": "box"}})
    assert '"sides" is for shape = "box"' in error_of({"world": {"sides": [4, 4, 4]}})
    assert '"size" is for shape = "cube"' in error_of(
        {"world": {"shape": "box", "size": 4, "sides": [4, 4, 4]}}
    )


def test_an_unknown_key_is_rejected_and_the_allowed_keys_are_listed() -> None:
    """extra="forbid" everywhere: a typo names itself and what was meant."""
    assert error_of({"run": {"sed": 3}}) == (
        "s.toml: run.sed: unknown key (allowed: goal, heal_at, max_steps, model, monitor_every,"
        " seed, watchdog)"
    )
    assert error_of({"wrold": {}}).startswith("s.toml: wrold: unknown key (allowed: ")
    assert "output.jsn: unknown key (allowed: json, trace)" in error_of({"output": {"jsn": "x"}})


def test_values_of_the_wrong_type_are_rejected_not_coerced() -> None:
    """Strict types: a string, a bool or a float where an integer belongs is an error."""
    assert "run.seed: must be an integer, got 'one'" in error_of({"run": {"seed": "one"}})
    assert "run.seed: must be an integer, got True" in error_of({"run": {"seed": True}})
    assert "run.max_steps: must be an integer, got 1.5" in error_of({"run": {"max_steps": 1.5}})
    assert "faults.drop: must be a number, got 'high'" in error_of({"faults": {"drop": "high"}})
    assert "faults: must be a table, got 3" in error_of({"faults": 3})


def test_an_unknown_model_is_rejected_with_the_choices() -> None:
    """The execution model is one of the four runtimes."""
    assert error_of({"run": {"model": "warp"}}) == (
        "s.toml: run.model: must be one of 'serial', 'synchronous', 'asynchronous' or"
        " 'wallclock', got 'warp'"
    )


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"run": {"max_steps": 0}}, "run.max_steps: must be an integer >= 1, got 0"),
        ({"run": {"monitor_every": -1}}, "run.monitor_every: must be an integer >= 0, got -1"),
        ({"run": {"goal": 0}}, "run.goal: must be an integer >= 1, got 0"),
        ({"faults": {"delay_max": -2}}, "faults.delay_max: must be an integer >= 0, got -2"),
        ({"faults": {"move_delay_max": 0}}, "faults.move_delay_max: must be an integer >= 1"),
        ({"runtime": {"latency": [0.5, 0.1]}}, "runtime.latency: must be [low, high] with 0"),
        ({"runtime": {"period_jitter": 1.0}}, "runtime.period_jitter: must be at least 0 and"),
        ({"runtime": {"seconds_per_step": 0.0}}, "runtime.seconds_per_step: must be a number of"),
    ],
)
def test_out_of_range_numbers_are_rejected_naming_the_key(
    data: dict[str, Any], expected: str
) -> None:
    """Limits, counts and timings have bounds, each reported under its dotted key."""
    assert expected in error_of(data)


def test_every_problem_of_a_file_is_reported_at_once() -> None:
    """One error lists all the bad keys, separated by semicolons."""
    msg = error_of({"run": {"seed": -1}, "faults": {"drop": 2.0}, "extra": 1})
    assert "run.seed: must be an integer >= 0, got -1" in msg
    assert "faults.drop: must be between 0 and 1, got 2.0" in msg
    assert "extra: unknown key" in msg
    assert msg.count(";") == 2


def test_unreadable_files_raise_a_scenario_error_naming_the_file(tmp_path: Path) -> None:
    """A missing file, a directory and invalid TOML are scenario errors, not tracebacks."""
    with pytest.raises(ScenarioError, match=r"nope\.toml: no such scenario file"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)
    with pytest.raises(ScenarioError, match=r"bad\.toml: not valid TOML: .*line 2"):
        load_scenario(write(tmp_path, "[run]\nseed = = 3\n", "bad.toml"))


# --- overrides and the simulation -----------------------------------------------------------


def test_overrides_are_validated_like_the_file() -> None:
    """Dotted-key overrides give a new scenario, checked by the same rules."""
    s = Scenario.default().override({"run.seed": 7, "faults.drop": 0.25})
    assert (s.run.seed, s.faults.drop) == (7, 0.25)
    assert Scenario.default().run.seed == 1
    with pytest.raises(ScenarioError, match=r"^cli: faults\.drop: must be between 0 and 1"):
        Scenario.default().override({"faults.drop": 3.0}, source="cli")
    with pytest.raises(ScenarioError, match=r"run\.speed: unknown key"):
        Scenario.default().override({"run.speed": 3})


def test_a_size_override_makes_a_cube_with_its_own_goal() -> None:
    """Overriding world.size turns a box or a cube with a set goal into a cube of that side."""
    box = Scenario.from_dict({"world": {"shape": "box", "sides": [4, 6, 8]}, "run": {"goal": 2}})
    s = box.override({"world.size": 8})
    assert (s.world.shape, s.world.size, s.world.sides, s.goal) == ("cube", 8, None, 7)


def test_the_trace_header_records_the_run_but_not_where_results_go() -> None:
    """The header holds world, run (goal resolved), faults and runtime, not the output paths,
    so the same run written to two places gives the same bytes."""
    s = Scenario.from_dict({"output": {"trace": "a.jsonl", "json": "a.json"}})
    header = s.header()
    assert "output" not in header
    assert header["run"]["goal"] == 5
    assert header["world"]["size"] == 6
    assert header["convex_transitions"] is False  # where the replay reads the option


def test_to_simulation_builds_the_run_the_scenario_describes() -> None:
    """Model, seed, goal, limits, faults, monitors and the layout come from the scenario."""
    s = Scenario.from_dict(
        {
            "world": {"shape": "box", "sides": [4, 2, 4]},
            "run": {"model": "synchronous", "seed": 9, "max_steps": 50, "watchdog": 7},
            "faults": {"drop": 0.1, "move_delay_max": 2},
        }
    )
    sim = s.to_simulation()
    assert (sim.model, sim.seed, sim.goal, sim.max_steps, sim.watchdog) == (
        "synchronous",
        9,
        3,
        50,
        7,
    )
    assert sim.faults == Faults(drop=0.1, move_delay_max=2)
    assert sim.layout.n == 4 * 2 * 4
    assert sim.scenario == s.header()
    assert s.to_simulation({"run.seed": 3}).seed == 3


def test_runtime_options_reach_only_the_models_that_use_them() -> None:
    """[runtime] configures the asynchronous and wall-clock models; the others ignore it."""
    runtime = {"latency": [0.1, 0.2], "period_jitter": 0.05, "seconds_per_step": 0.001}
    s = Scenario.from_dict({"world": {"size": 4}, "runtime": runtime})
    assert s.runtime.options("serial") == {}
    assert s.runtime.options("synchronous") == {}
    assert s.runtime.options("asynchronous") == {"latency": (0.1, 0.2), "period_jitter": 0.05}
    assert s.runtime.options("wallclock")["seconds_per_step"] == 0.001
    rt = s.to_simulation({"run.model": "asynchronous"}).runtime
    assert (rt.lat_lo, rt.lat_hi) == (0.1, 0.2)
    assert s.to_simulation().model == "serial"


async def test_a_scenario_runs_to_its_goal() -> None:
    """The simulation of a small scenario reaches its goal with no violation."""
    outcome = await Scenario.from_dict({"world": {"size": 4}}).to_simulation().run()
    assert outcome.metrics["reached"] is True
    assert outcome.metrics["violations"] == 0
    assert outcome.deadlock is None


def test_every_message_lost_is_refused_unless_the_faults_heal() -> None:
    """drop = 1 alone can never move the robot: refused, naming both keys; with run.heal_at
    it is a blackout that ends (the soak's safety phase, or an experiment), and accepted."""
    err = error_of({"faults": {"drop": 1.0}})
    assert "faults: drop = 1 loses every message and run.heal_at = 0 never ends it" in err
    s = Scenario.from_dict({"faults": {"drop": 1.0}, "run": {"heal_at": 20}}, "s.toml")
    assert s.faults.drop == 1.0 and s.run.heal_at == 20
