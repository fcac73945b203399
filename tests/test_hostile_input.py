"""Hostile input and outputs: bounded scenario values, outputs refused before the run,
and the command line's own usage errors, each one line ``robomotion: ...``."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.files import atomic_path
from robomotion_actors.output.trace import TraceWriter
from robomotion_actors.runs.scenario import (
    BYTES_PER_MODULE,
    Scenario,
    ScenarioError,
    estimated_bytes,
    machine_bytes,
)

runner = CliRunner()


def invoke(*args: str) -> Any:
    return runner.invoke(app, list(args))


def one_line(result: Any, code: int = 2) -> str:
    """The single stderr line of a failed command (asserting there is only one)."""
    assert result.exit_code == code, result.output
    assert result.stderr.startswith("robomotion: "), result.stderr
    assert result.stderr.count("\n") == 1, result.stderr
    return result.stderr


def error_of(data: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as caught:
        Scenario.from_dict(data)
    return str(caught.value)


def scenario_file(tmp_path: Path, text: str) -> str:
    path = tmp_path / "s.toml"
    path.write_text(text)
    return str(path)


# --- every scenario value is bounded -----------------------------------------------------------


def test_a_robot_too_large_for_memory_is_refused_with_its_estimate() -> None:
    """size = 1000000000 is refused up front, saying how much memory it would need."""
    message = error_of({"world": {"size": 1_000_000_000}})
    assert "world: cube of side 1000000000 is 1,000,000,000,000,000,000,000,000,000 modules" in (
        message
    )
    assert f"({BYTES_PER_MODULE:,} bytes a module), more than the" in message
    result = invoke("run", "--size", "1000000000")
    assert "needs about" in one_line(result)


def test_the_largest_robot_that_fits_is_accepted_and_one_more_side_is_not() -> None:
    """The bound is this machine's memory against the estimate, nothing arbitrary."""
    have = machine_bytes()
    side = 4
    while estimated_bytes((side + 2) ** 3) <= have:
        side += 2
    assert Scenario.from_dict({"world": {"size": side}}).world.size == side
    assert "needs about" in error_of({"world": {"size": side + 2}})
    assert "needs about" in error_of({"world": {"shape": "box", "sides": [side + 2] * 3}})


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"runtime": {"latency": [0.1, float("inf")]}}, "runtime.latency: must be two finite"),
        ({"runtime": {"latency": [float("nan"), 1.0]}}, "runtime.latency: must be two finite"),
        ({"runtime": {"seconds_per_step": float("inf")}}, "runtime.seconds_per_step: must be"),
        ({"runtime": {"seconds_per_step": float("nan")}}, "runtime.seconds_per_step: must be"),
        ({"runtime": {"period_jitter": float("nan")}}, "runtime.period_jitter: must be"),
        ({"faults": {"drop": float("nan")}}, "faults.drop: must be between 0 and 1, got nan"),
        ({"faults": {"duplicate": float("inf")}}, "faults.duplicate: must be between 0 and 1"),
    ],
)
def test_nan_and_infinity_are_refused_wherever_a_finite_number_is_meant(
    data: dict[str, Any], expected: str
) -> None:
    """Latency bounds, seconds per step and probabilities must be finite numbers."""
    assert expected in error_of(data)


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"run": {"seed": 2**64}}, "run.seed: must be at most"),
        ({"run": {"max_steps": 10**12}}, "run.max_steps: must be at most"),
        ({"run": {"watchdog": 10**12}}, "run.watchdog: must be at most"),
        ({"faults": {"delay_max": 10**9}}, "faults.delay_max: must be at most"),
        ({"faults": {"move_delay_max": 10**9}}, "faults.move_delay_max: must be at most"),
        ({"world": {"shape": "box", "sides": [200_000, 2, 2]}}, "box length must be at most"),
        ({"name": "x" * 201}, "name: must be at most 200 characters"),
        ({"output": {"trace": "a\0b"}}, "output.trace: must be a path, got a string with a NUL"),
        ({"output": {"json": ""}}, "output.json: must be a path, got an empty string"),
    ],
)
def test_every_count_and_text_has_an_upper_bound(data: dict[str, Any], expected: str) -> None:
    """Seeds, step counts, delays, box sides, names and paths are all bounded."""
    assert expected in error_of(data)


@pytest.mark.parametrize(
    ("faults", "expected"),
    [
        ({"drop": 1.0}, "drop = 1 loses every message"),
        ({"skip_turn": 1.0}, "skip_turn = 1 skips every turn"),
        ({"pause": 1.0, "pause_max": 3}, "pause = 1 pauses every turn"),
    ],
)
def test_a_scenario_that_can_never_progress_is_refused(
    faults: dict[str, Any], expected: str, tmp_path: Path
) -> None:
    """Every message lost, every turn skipped or paused: refused rather than run (exit 2)."""
    assert f"faults: {expected}" in error_of({"faults": faults})
    text = "[faults]\n" + "".join(f"{k} = {v}\n" for k, v in faults.items())
    assert expected in one_line(invoke("run", scenario_file(tmp_path, text)))


def test_a_goal_beyond_max_steps_still_runs() -> None:
    """A short run on purpose (max_steps below the goal) is a legitimate request."""
    assert Scenario.from_dict({"run": {"max_steps": 2}}).run.max_steps == 2


# --- outputs -----------------------------------------------------------------------------------


@pytest.mark.parametrize("device", ["/dev/null", "/dev/full"])
@pytest.mark.parametrize("option", ["trace", "json"])
def test_a_device_as_an_output_is_refused_before_the_run(
    tmp_path: Path, device: str, option: str
) -> None:
    """/dev/null or /dev/full as trace or metrics: exit 2 at once, the device untouched."""
    before = os.stat(device)
    path = scenario_file(tmp_path, f'[world]\nsize = 4\n[output]\n{option} = "{device}"\n')
    message = one_line(invoke("run", path))
    assert f"{device}: is a device, not a regular file" in message
    after = os.stat(device)
    assert (after.st_mode, after.st_rdev, after.st_ino) == (
        before.st_mode,
        before.st_rdev,
        before.st_ino,
    )


def test_a_directory_as_the_trace_is_refused(tmp_path: Path) -> None:
    """A directory is not a trace file."""
    message = one_line(invoke("run", "--size", "4", "--trace", str(tmp_path)))
    assert "is a directory, not a regular file" in message


def test_the_scenario_file_itself_as_an_output_is_refused(tmp_path: Path) -> None:
    """Writing the trace over the scenario would destroy it: exit 2, the file intact."""
    path = scenario_file(tmp_path, "[world]\nsize = 4\n")
    message = one_line(invoke("run", path, "--trace", path))
    assert "the scenario file and the trace are one path" in message
    assert Path(path).read_text() == "[world]\nsize = 4\n"


def test_trace_and_metrics_on_one_path_are_refused(tmp_path: Path, monkeypatch) -> None:
    """Two results cannot share a file, even spelled differently (or through a link)."""
    (tmp_path / "sub").mkdir()
    os.symlink(tmp_path / "r.json", tmp_path / "link.json")
    monkeypatch.chdir(tmp_path)
    for trace in ("r.json", "sub/../r.json", "link.json"):
        text = f'[world]\nsize = 4\n[output]\ntrace = "{trace}"\njson = "{tmp_path / "r.json"}"\n'
        message = one_line(invoke("run", scenario_file(tmp_path, text)))
        assert "the trace and the metrics file are one path" in message


def test_a_metrics_path_that_cannot_be_written_is_found_before_the_run(tmp_path: Path) -> None:
    """An unwritable metrics path fails at once (exit 2), not after the run."""
    path = scenario_file(tmp_path, '[world]\nsize = 4\n[output]\njson = "/proc/metrics.json"\n')
    message = one_line(invoke("run", path, "--trace", str(tmp_path / "t.jsonl")))
    assert "metrics file /proc/metrics.json: cannot write in /proc" in message
    assert not (tmp_path / "t.jsonl").exists()


def test_a_dash_writes_the_trace_straight_to_stdout(tmp_path: Path) -> None:
    """--trace - streams the trace on stdout (the summary goes to stderr) and it verifies."""
    result = invoke("run", "--size", "4", "--trace", "-")
    assert result.exit_code == 0, result.output
    trace = tmp_path / "stdout.jsonl"
    trace.write_text(result.stdout)
    assert json.loads(result.stdout.splitlines()[0])["type"] == "header"
    assert verify_trace(trace)["ok"]
    assert "reached the goal" in result.stderr


def test_a_dash_for_both_the_trace_and_the_printed_metrics_is_refused() -> None:
    """--trace - with --json would mix two results on stdout."""
    message = one_line(invoke("run", "--size", "4", "--trace", "-", "--json"))
    assert "one path: standard output" in message


def test_a_linked_output_replaces_the_file_the_link_names(tmp_path: Path) -> None:
    """A symbolic link is followed: the link stays, the file it names gets the trace."""
    target = tmp_path / "real.jsonl"
    target.write_text("old\n")
    link = tmp_path / "link.jsonl"
    os.symlink(target, link)
    result = invoke("run", "--size", "4", "--trace", str(link), "--json")
    assert result.exit_code == 0, result.output
    assert link.is_symlink() and verify_trace(target)["ok"]


def test_the_writers_themselves_never_rename_over_a_device(tmp_path: Path) -> None:
    """Below the command line too: TraceWriter and atomic_path refuse a non-regular file."""
    with pytest.raises(OSError, match="not a regular file"):
        TraceWriter("/dev/null", seed=1, scenario={})
    with pytest.raises(OSError, match="not a regular file"):
        with atomic_path(Path("/dev/null")):
            pass
    with pytest.raises(OSError, match="is a directory"):
        TraceWriter(tmp_path, seed=1, scenario={})


def test_render_refuses_to_draw_over_its_own_trace(tmp_path: Path) -> None:
    """--out on the trace, or picture and page on one path: exit 2 before drawing."""
    trace = tmp_path / "t.jsonl"
    assert invoke("run", "--size", "4", "--trace", str(trace), "--json").exit_code == 0
    before = trace.read_bytes()
    assert "the trace and the picture are one path" in one_line(
        invoke("trace", "render", str(trace), "--out", str(trace))
    )
    page = str(tmp_path / "p.png")
    assert "the picture and the page are one path" in one_line(
        invoke("trace", "render", str(trace), "--out", page, "--html", page)
    )
    assert trace.read_bytes() == before


# --- the command line's own usage errors -------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["run", "--size", "abc"], "Invalid value for '--size'"),
        (["run", "--bogus"], "No such option: --bogus"),
        (["run", "--model", "quantum"], "Invalid value for '--model'"),
        (["frobnicate"], "No such command 'frobnicate'"),
        (["trace", "verify"], "Missing argument"),
        (["trace", "render", "x.jsonl", "--step", "many"], "Invalid value for '--step'"),
        (["run", "--drop-rate"], "Option '--drop-rate' requires an argument"),
        (["bench", "--bogus"], "No such option: --bogus (robomotion bench)"),
    ],
)
def test_usage_errors_are_one_line_with_exit_2(args: list[str], expected: str) -> None:
    """click's usage errors come out as robomotion: ... on one line, exit 2."""
    assert expected in one_line(invoke(*args))


def test_help_is_still_help() -> None:
    """--help prints the usage and exits 0."""
    result = invoke("run", "--help")
    assert result.exit_code == 0 and "Usage" in result.stdout
