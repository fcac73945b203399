"""The robomotion command: run, trace verify, exit codes and error messages."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from cli.app import app

ROOT = Path(__file__).resolve().parent.parent
CUBE4 = str(ROOT / "configs" / "cube4.toml")
REQUIRED = {
    "steps",
    "distance",
    "reached",
    "steps_per_unit",
    "sam",
    "actuations",
    "messages_sent",
    "messages_delivered",
    "messages_dropped",
    "moves_granted",
    "moves_denied",
    "violations",
    "wall_seconds",
    "peak_rss_bytes",
}

runner = CliRunner()


def invoke(*args: str) -> Any:
    return runner.invoke(app, list(args))


def metrics_of(result: Any) -> dict[str, Any]:
    return json.loads(result.stdout.splitlines()[-1])


def scenario_file(tmp_path: Path, text: str, name: str = "s.toml") -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def traced_run(tmp_path: Path, name: str, *args: str) -> Path:
    path = tmp_path / name
    result = invoke("run", CUBE4, "--json", "--trace", str(path), *args)
    assert result.exit_code == 0, result.output
    return path


# --- run ---------------------------------------------------------------------------------------


def test_run_with_no_arguments_runs_the_default_scenario_to_its_goal() -> None:
    """`robomotion run` alone runs the cube of side 6 and prints the summary table."""
    result = invoke("run")
    assert result.exit_code == 0, result.output
    for label in ("robomotion run: default", "cube of side 6 (216 modules)", "steps T", "SAM rate"):
        assert label in result.stdout
    assert "reached the goal, no violation, no deadlock" in result.stdout


def test_the_summary_table_reports_the_metrics_of_spec_7() -> None:
    """Steps, distance, rates, messages, moves, violations, deadlock, time and memory."""
    result = invoke("run", CUBE4)
    assert result.exit_code == 0, result.output
    for label in (
        "steps T",
        "distance travelled",
        "reached",
        "steps per unit T/D",
        "SAM rate",
        "actuations",
        "messages sent",
        "messages delivered",
        "messages dropped",
        "moves granted",
        "moves denied",
        "violations",
        "deadlock",
        "wall time",
        "peak memory",
        "messages delivered per second",
        "moves per second",
    ):
        assert label in result.stdout


def test_run_json_prints_exactly_one_json_object_with_the_required_metrics() -> None:
    """--json: stdout is one line, one object, with every metric the spec asks for."""
    result = invoke("run", CUBE4, "--json")
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert len(lines) == 1
    m = json.loads(lines[0])
    assert REQUIRED <= set(m)
    assert m["reached"] is True and m["violations"] == 0 and m["deadlock"] is False
    assert m["scenario"] == "cube4" and m["modules"] == 64


def test_no_progress_bar_is_drawn_when_stderr_is_not_a_terminal() -> None:
    """The progress bar is for people at a terminal; pipes and logs stay clean."""
    result = invoke("run", CUBE4)
    assert result.exit_code == 0
    assert result.stderr == ""


def test_options_override_the_scenario_file() -> None:
    """--seed, --model, --size, --drop-rate, --monitor-every and --max-steps win over the file."""
    result = invoke(
        "run",
        str(ROOT / "configs" / "faults.toml"),
        "--json",
        "--seed",
        "4",
        "--model",
        "synchronous",
        "--size",
        "4",
        "--drop-rate",
        "0.05",
        "--monitor-every",
        "2",
        "--max-steps",
        "5000",
    )
    assert result.exit_code == 0, result.output
    m = metrics_of(result)
    assert (m["seed"], m["model"], m["modules"], m["goal"], m["monitor_every"]) == (
        4,
        "synchronous",
        64,
        3,
        2,
    )


@pytest.mark.parametrize("model", ["serial", "synchronous", "asynchronous", "wallclock"])
def test_every_execution_model_runs_from_the_command_line(model: str) -> None:
    """The same cube reaches its goal under each of the four runtimes."""
    result = invoke("run", CUBE4, "--json", "--model", model)
    assert result.exit_code == 0, result.output
    assert metrics_of(result)["model"] == model


def test_run_exits_1_when_the_goal_is_not_reached() -> None:
    """A run cut short by --max-steps is a failure, reported as such."""
    result = invoke("run", CUBE4, "--max-steps", "3")
    assert result.exit_code == 1
    assert "FAILED" in result.stdout
    result = invoke("run", CUBE4, "--max-steps", "3", "--json")
    assert result.exit_code == 1
    assert metrics_of(result)["reached"] is False


def test_goal_sets_the_distance_to_travel_also_for_a_cube_given_by_size() -> None:
    """--goal D stops the run at the first step that travels D, whatever --size says
    (which alone makes the goal its side - 1); the same run to its own goal goes further."""
    result = invoke("run", "--size", "6", "--goal", "2", "--json")
    assert result.exit_code == 0, result.output
    short = metrics_of(result)
    assert short["goal"] == 2 and short["reached"] and 2 <= short["distance"] < 3
    full = metrics_of(invoke("run", "--size", "6", "--json"))
    assert full["goal"] == 5 and full["steps"] > short["steps"]
    assert metrics_of(invoke("run", CUBE4, "--goal", "2", "--json"))["goal"] == 2


def test_a_deadlock_is_reported_with_the_stuck_lgroups(tmp_path: Path) -> None:
    """With (almost) every message lost nothing moves; the watchdog reports the stuck L-groups."""
    path = scenario_file(
        tmp_path, "[world]\nsize = 4\n[run]\nwatchdog = 10\n[faults]\ndrop = 0.999\n"
    )
    result = invoke("run", path)
    assert result.exit_code == 1
    assert "stuck L-groups at step 10" in result.stdout
    result = invoke("run", path, "--json")
    assert result.exit_code == 1
    m = metrics_of(result)
    assert m["deadlock"] is True
    assert len(m["deadlock_report"]["lgroups"]) == 8  # the back and front L-groups of 4 tunnels


def test_the_metrics_file_is_written_atomically(tmp_path: Path) -> None:
    """[output] json gets the same object as --json, with no temporary file left behind."""
    out = tmp_path / "results" / "m.json"
    path = scenario_file(tmp_path, f'[world]\nsize = 4\n[output]\njson = "{out.as_posix()}"\n')
    result = invoke("run", path, "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text()) == metrics_of(result)
    assert sorted(p.name for p in out.parent.iterdir()) == ["m.json"]


# --- traces ----------------------------------------------------------------------------------


def test_a_run_trace_is_accepted_by_trace_verify(tmp_path: Path) -> None:
    """--trace writes a trace whose replay is legal and violation-free (exit 0)."""
    path = traced_run(tmp_path, "run.jsonl")
    result = invoke("trace", "verify", str(path))
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["ok"] is True and summary["illegal_count"] == 0
    assert summary["modules"] == 64 and summary["distance"] >= 3


def test_a_faulty_asynchronous_run_writes_a_trace_that_verifies(tmp_path: Path) -> None:
    """Delayed moves and lossy messages still give a legal trace."""
    path = tmp_path / "faults.jsonl"
    result = invoke(
        "run", str(ROOT / "configs" / "faults.toml"), "--json", "--trace", str(path),
        "--model", "asynchronous", "--size", "4",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert invoke("trace", "verify", str(path)).exit_code == 0


def test_a_tampered_trace_is_rejected(tmp_path: Path) -> None:
    """Moving one module somewhere it cannot go makes trace verify exit 1."""
    path = traced_run(tmp_path, "run.jsonl")
    records = [json.loads(line) for line in path.read_text().splitlines()]
    step = next(r for r in records if r["type"] == "step")
    src = step["moves"][0][1]
    step["moves"][0][2] = [src[0], src[1], src[2] + 5]
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    result = invoke("trace", "verify", str(path))
    assert result.exit_code == 1
    summary = json.loads(result.stdout)
    assert summary["ok"] is False and summary["illegal_count"] >= 1


def test_a_malformed_trace_is_rejected_with_one_line_on_stderr(tmp_path: Path) -> None:
    """A file that is not a trace: one clear line, exit 1, no traceback."""
    path = tmp_path / "bad.jsonl"
    path.write_text('{"type": "header"\n')
    result = invoke("trace", "verify", str(path))
    assert result.exit_code == 1
    assert result.stdout == ""
    assert len(result.stderr.strip().splitlines()) == 1
    assert "not a valid trace" in result.stderr and "malformed JSON" in result.stderr


def test_verifying_a_missing_trace_is_a_usage_error(tmp_path: Path) -> None:
    """A trace that is not there, or a directory: exit 2 with the path named."""
    result = invoke("trace", "verify", str(tmp_path / "none.jsonl"))
    assert result.exit_code == 2
    assert "none.jsonl: no such trace file" in result.stderr
    assert invoke("trace", "verify", str(tmp_path)).exit_code == 2


def test_the_same_seed_gives_identical_trace_bytes(tmp_path: Path) -> None:
    """Two runs of one scenario and seed write byte-identical traces."""
    a = traced_run(tmp_path, "a.jsonl", "--seed", "5")
    b = traced_run(tmp_path, "b.jsonl", "--seed", "5")
    assert a.read_bytes() == b.read_bytes()


def test_different_seeds_give_different_traces(tmp_path: Path) -> None:
    """The seed fixes the schedule, so another seed gives another run."""
    a = traced_run(tmp_path, "a.jsonl", "--seed", "1")
    b = traced_run(tmp_path, "b.jsonl", "--seed", "2")
    assert a.read_text().splitlines()[2:-1] != b.read_text().splitlines()[2:-1]


# --- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "args", "expected"),
    [
        ("[run]\nspeed = 3\n", (), "run.speed: unknown key"),
        ("[faults]\ndrop = 1.5\n", (), "faults.drop: must be between 0 and 1, got 1.5"),
        ("[world]\nsize = 5\n", (), "world.size: must be an even number >= 4, got 5"),
        ('[run]\nmodel = "warp"\n', (), "run.model: must be one of 'serial'"),
        ("[run\n", (), "not valid TOML"),
        ("", ("--size", "5"), "world.size (--size): must be an even number >= 4, got 5"),
        ("", ("--drop-rate", "1.5"), "faults.drop (--drop-rate): must be between 0 and 1"),
        ("", ("--seed", "-1"), "run.seed (--seed): must be an integer >= 0, got -1"),
        ("", ("--max-steps", "0"), "run.max_steps (--max-steps): must be an integer >= 1"),
        ("", ("--goal", "0"), "run.goal (--goal): must be an integer >= 1"),
    ],
)
def test_bad_input_exits_2_with_a_message_naming_the_problem(
    tmp_path: Path, text: str, args: tuple[str, ...], expected: str
) -> None:
    """A bad scenario key or value, in the file or in an option: one message, exit 2."""
    result = invoke("run", scenario_file(tmp_path, text), *args)
    assert result.exit_code == 2, result.output
    assert expected in result.stderr
    assert result.stderr.startswith("robomotion: ")
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.output
    assert result.stdout == ""


def test_a_missing_scenario_file_is_a_usage_error(tmp_path: Path) -> None:
    """The path is named, exit 2."""
    result = invoke("run", str(tmp_path / "nope.toml"))
    assert result.exit_code == 2
    assert "nope.toml: no such scenario file" in result.stderr


def test_an_unknown_model_option_is_a_usage_error() -> None:
    """--model takes one of the four names; anything else is refused by the parser."""
    result = invoke("run", "--model", "warp")
    assert result.exit_code == 2
    assert "warp" in result.stderr
    assert "Traceback" not in result.output


def test_the_bench_group_is_loaded_only_when_present() -> None:
    """Without cli/bench.py, `robomotion bench` says so (exit 2); with it, its help works."""
    result = invoke("bench", "--help")
    if importlib.util.find_spec("cli.bench") is None:
        assert result.exit_code == 2
        assert "bench is not available" in result.stderr
    else:
        assert result.exit_code == 0, result.output


def test_the_command_runs_in_a_real_process_with_real_exit_codes(tmp_path: Path) -> None:
    """As a user would call it: exit 0 on success, 2 and no traceback on bad input."""
    command = [sys.executable, "-m", "cli.app"]
    ok = subprocess.run([*command, "run", CUBE4, "--json"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert REQUIRED <= set(json.loads(ok.stdout.splitlines()[-1]))
    bad = subprocess.run(
        [*command, "run", scenario_file(tmp_path, "[faults]\nsdrop = 0.1\n")],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2
    assert "faults.sdrop: unknown key" in bad.stderr
    assert "Traceback" not in bad.stderr
