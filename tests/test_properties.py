"""Property tests (Hypothesis, bounded and derandomized): generated scenario files and
trace files thrown at the loaders and at the command line give a result or one
clear error (exit 2, or 1 for an illegal trace), never a traceback."""

from __future__ import annotations

import asyncio
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.checks.replay import verify_trace
from robomotion_actors.output.render import load_replay
from robomotion_actors.output.trace import TraceError, convert_trace, read_trace
from robomotion_actors.runs.scenario import Scenario, ScenarioError, load_scenario

runner = CliRunner()

BOUNDED = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def one_line_error(result: Any, codes: tuple[int, ...]) -> None:
    """A command ended with 0 or one of ``codes``, with no traceback; whatever it says on
    stderr is one line ``robomotion: ...`` (a "no" answer, exit 1, may instead be a
    summary on stdout)."""
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    assert result.exit_code == 0 or result.exit_code in codes, (result.exit_code, result.output)
    if result.stderr or result.exit_code == 2:
        assert result.stderr.startswith("robomotion: "), result.stderr
        assert result.stderr.count("\n") == 1, result.stderr


# --- scenarios ---------------------------------------------------------------------------------

KEYS = {
    "world": ["shape", "size", "sides"],
    "run": ["model", "seed", "max_steps", "goal", "monitor_every", "watchdog"],
    "faults": [
        "drop", "controller_drop", "duplicate", "delay_max", "mailbox_capacity", "skip_turn",
        "pause", "pause_max", "move_delay_max",
    ],
    "runtime": ["latency", "period_jitter", "seconds_per_step"],
    "output": ["trace", "json"],
}  # fmt: skip

scalars = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=20),
    st.sampled_from(["cube", "box", "serial", "asynchronous", "nope", "", "\0"]),
)
values = st.one_of(
    scalars,
    st.lists(scalars, max_size=4),
    st.dictionaries(st.text(max_size=5), scalars, max_size=3),
)
tables = st.fixed_dictionaries(
    {},
    optional={
        table: st.dictionaries(
            st.one_of(st.sampled_from(keys), st.text(max_size=8)), values, max_size=5
        )
        for table, keys in KEYS.items()
    },
)
scenarios = st.builds(
    lambda t, top: {**top, **t},
    tables,
    st.dictionaries(
        st.sampled_from(["name", "description", "convex_transitions", "extra"]), values, max_size=3
    ),
)


@BOUNDED
@given(data=scenarios)
def test_any_scenario_data_validates_or_names_its_problems_on_one_line(
    data: dict[str, Any],
) -> None:
    """Scenario.from_dict: a valid scenario, or a ScenarioError of one line, nothing else."""
    try:
        s = Scenario.from_dict(data, "generated")
    except ScenarioError as e:
        assert "\n" not in str(e) and str(e).startswith("generated: ")
        return
    assert s.goal >= 1 and s.world.modules >= 64
    for p in (s.faults.drop, s.faults.skip_turn, s.faults.duplicate):
        assert 0 <= p <= 1 and math.isfinite(p)
    if s.runtime.latency is not None:
        assert all(math.isfinite(v) for v in s.runtime.latency)


def toml_value(v: Any) -> str:
    """A tiny TOML writer for the generated values (the standard library only reads TOML)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def toml_text(data: dict[str, Any]) -> str:
    lines = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in data.items() if k not in KEYS]
    for table in KEYS:
        if table in data:
            lines.append(f"[{table}]")
            lines += [f"{json.dumps(k)} = {toml_value(v)}" for k, v in data[table].items()]
    return "\n".join(lines) + "\n"


@BOUNDED
@given(data=scenarios, noise=st.one_of(st.just(b""), st.binary(max_size=30)))
def test_any_scenario_file_loads_or_fails_with_one_scenario_error(
    data: dict[str, Any], noise: bytes
) -> None:
    """load_scenario on generated TOML (sometimes with bytes thrown in): one error type."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "generated.toml"
        path.write_bytes(toml_text(data).encode("utf-8", "surrogatepass") + noise)
        try:
            load_scenario(path)
        except ScenarioError as e:
            assert "\n" not in str(e)


# --- traces ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def honest(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[str], bytes]:
    """A real trace of a cube of side 4 (a few steps), as JSON Lines and as binary."""
    folder = tmp_path_factory.mktemp("props")
    s = Scenario.default().override({"world.size": 4, "run.max_steps": 6})
    asyncio.run(s.to_simulation(trace_path=folder / "t.jsonl").run())
    convert_trace(folder / "t.jsonl", folder / "t.rmt")
    return (folder / "t.jsonl").read_text().splitlines(), (folder / "t.rmt").read_bytes()


json_values = st.recursive(
    st.one_of(
        st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False), st.text(max_size=8)
    ),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=12,
)


@st.composite
def mutated_lines(draw: Any, lines: list[str]) -> bytes:
    """A trace with a few random edits: lines dropped, repeated, swapped or replaced, a
    field of a record given a random value, the bytes cut short."""
    out = list(lines)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(out) - 1))
        how = draw(st.sampled_from(["drop", "repeat", "swap", "json", "field", "garbage"]))
        if how == "drop" and len(out) > 1:
            del out[i]
        elif how == "repeat":
            out.insert(i, out[i])
        elif how == "swap":
            j = draw(st.integers(0, len(out) - 1))
            out[i], out[j] = out[j], out[i]
        elif how == "json":
            out[i] = json.dumps(draw(json_values))
        elif how == "field":
            try:
                record = json.loads(out[i])
            except ValueError:
                continue  # a line an earlier edit already spoiled
            if not isinstance(record, dict):
                continue
            key = draw(st.sampled_from(sorted(record) + ["type", "t", "extra"]))
            record[key] = draw(json_values)
            out[i] = json.dumps(record)
        else:
            out[i] = draw(st.text(max_size=30))
    data = ("\n".join(out) + "\n").encode("utf-8", "surrogatepass")
    if draw(st.booleans()):
        data = data[: draw(st.integers(0, len(data)))]
    return data


def read_both(path: Path) -> None:
    """Every reader refuses what the one reader's grammar refuses, with its very message;
    past the grammar, verify may still refuse a header without a goal, and render a
    trace that contradicts itself (verify counts that as illegal moves instead)."""
    outcomes = []
    for reader in (lambda p: list(read_trace(p)), verify_trace, load_replay):
        try:
            reader(path)
            outcomes.append("read")
        except TraceError as e:
            assert "\n" not in str(e)
            outcomes.append(str(e))
    grammar, verified, rendered = outcomes
    if grammar != "read":
        assert verified == rendered == grammar


@BOUNDED
@given(data=st.data())
def test_any_mutated_trace_is_read_or_refused_alike_by_every_reader(
    honest: tuple[list[str], bytes], data: st.DataObject
) -> None:
    """Generated edits of a real trace: a TraceError of one line or a summary, never
    another exception, and the one reader decides the same for verify and render."""
    content = data.draw(mutated_lines(honest[0]))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.jsonl"
        path.write_bytes(content)
        read_both(path)


@BOUNDED
@given(data=st.data())
def test_any_corrupted_binary_trace_is_read_or_refused(
    honest: tuple[list[str], bytes], data: st.DataObject
) -> None:
    """Bytes of a binary trace flipped, cut or inserted: read or refused, never a crash."""
    blob = bytearray(honest[1])
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(blob) - 1))
        how = data.draw(st.sampled_from(["flip", "cut", "insert"]))
        if how == "flip":
            blob[i] ^= 1 << data.draw(st.integers(0, 7))
        elif how == "cut":
            del blob[i : i + data.draw(st.integers(1, 40))]
        else:
            blob[i:i] = data.draw(st.binary(min_size=1, max_size=8))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.rmt"
        path.write_bytes(bytes(blob))
        read_both(path)


# --- the command line --------------------------------------------------------------------------

option_values = st.one_of(
    st.sampled_from(["4", "6", "5", "0", "-3", "abc", "nan", "inf", "1e400", "", "-", "/dev/null"]),
    st.text(alphabet="0123456789.-e", max_size=6),
)
run_args = st.lists(
    st.one_of(
        st.tuples(
            st.sampled_from(["--size", "--seed", "--model", "--drop-rate", "--max-steps",
                             "--monitor-every", "--bogus"]),
            option_values,
        ),
        st.tuples(st.sampled_from(["--json", "--no-such-flag", "-x"])),
    ),
    max_size=4,
).map(lambda pairs: [a for pair in pairs for a in pair])  # fmt: skip


@settings(BOUNDED, max_examples=40)
@given(args=run_args)
def test_robomotion_run_with_any_options_succeeds_or_fails_on_one_line(args: list[str]) -> None:
    """Generated option lists for run: exit 0, 1 (goal missed) or 2 with one line."""
    if "--max-steps" not in args:
        args = [*args, "--max-steps", "40"]  # keep each accepted run short
    if "--size" in args:
        i = args.index("--size")
        if i + 1 < len(args) and args[i + 1].isdigit() and int(args[i + 1]) > 6:
            args[i + 1] = "4"
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)  # any file an accepted run writes stays in the temporary folder
        try:
            result = runner.invoke(app, ["run", *args])
        finally:
            os.chdir(cwd)
    one_line_error(result, (1, 2))


@settings(BOUNDED, max_examples=40)
@given(data=st.data(), command=st.sampled_from(["verify", "render", "convert"]))
def test_trace_commands_on_any_mutated_trace_exit_cleanly(
    honest: tuple[list[str], bytes], data: st.DataObject, command: str
) -> None:
    """verify (0 or 1), render and convert (0, 1 or 2) on generated traces: one line."""
    content = data.draw(mutated_lines(honest[0]))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.jsonl"
        path.write_bytes(content)
        extra = {
            "verify": [],
            "render": ["--out", str(Path(tmp) / "m.png")],
            "convert": [str(Path(tmp) / "m.rmt")],
        }[command]
        result = runner.invoke(app, ["trace", command, str(path), *extra])
    one_line_error(result, (1,) if command == "verify" else (1, 2))


@settings(BOUNDED, max_examples=30)
@given(data=scenarios)
def test_robomotion_run_on_any_scenario_file_succeeds_or_fails_on_one_line(
    data: dict[str, Any],
) -> None:
    """Generated scenario files through the command line: exit 0, 1 or 2, one line."""
    data = {k: v for k, v in data.items() if k != "output"}  # never write outside tmp
    try:  # keep the runs that would be accepted small and quick
        s = Scenario.from_dict(data)
        small = s.world.modules <= 1000 and s.run.model != "wallclock"
    except ScenarioError:
        small = True
    if not small:
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "generated.toml"
        path.write_text(toml_text(data), encoding="utf-8", errors="surrogatepass")
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            result = runner.invoke(app, ["run", str(path), "--max-steps", "20", "--json"])
        finally:
            os.chdir(cwd)
    one_line_error(result, (1, 2))
