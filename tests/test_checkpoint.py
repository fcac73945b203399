"""Checkpoints: a run stopped and resumed writes the trace of the run never
stopped, byte for byte, in every model; foreign checkpoints are refused."""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.output.trace import read_trace, trace_hash
from robomotion_actors.runs.checkpoint import (
    MAGIC,
    Checkpoints,
    read_checkpoint,
    resume,
)
from robomotion_actors.runs.scenario import Scenario, load_scenario

runner = CliRunner()
FAULTY = {
    "faults.drop": 0.2,
    "faults.duplicate": 0.1,
    "faults.delay_max": 2,
    "faults.skip_turn": 0.1,
    "faults.pause": 0.02,
    "faults.pause_max": 3,
    "faults.mailbox_capacity": 4,
    "faults.move_delay_max": 3,
    "run.heal_at": 70,
}


def scenario(model: str, size: int = 6) -> Scenario:
    return Scenario.default().override({"run.model": model, "world.size": size, **FAULTY})


def stop_at(step: int, sim) -> object:
    return lambda: sim.state is not None and sim.state.t >= step


def test_a_run_stopped_and_resumed_from_its_checkpoint_writes_the_same_trace(
    model: str, tmp_path: Path
) -> None:
    """Faults on, then healed; stopped at step 45 between checkpoints every 20
    steps, resumed in a fresh simulation: the whole trace hashes as the run never
    stopped, and so do the metrics the seed fixes."""
    s = scenario(model)
    whole = tmp_path / "whole.jsonl"
    expected = asyncio.run(s.to_simulation(trace_path=whole).run())
    assert expected.metrics["reached"]

    stopped = tmp_path / "stopped.jsonl"
    ck_path = tmp_path / "run.checkpoint"
    sim = s.to_simulation(trace_path=stopped)
    sim.checkpoints = Checkpoints(ck_path, 20, s)
    first = asyncio.run(sim.run(should_stop=stop_at(45, sim)))
    assert first.interrupted and first.metrics["steps"] == 45
    assert sim.checkpoints.written == 3  # steps 20, 40 and 45 (where it stopped)
    end = list(read_trace(stopped))[-1]
    assert end["incomplete"] is True and end["t"] == 45

    ck = read_checkpoint(ck_path)
    assert ck.step == 45
    again = resume(ck, s)  # the trace goes where the stopped run wrote it
    outcome = asyncio.run(again.run())
    assert trace_hash(stopped) == trace_hash(whole)
    assert outcome.metrics["steps"] == expected.metrics["steps"]
    for key in ("moves_granted", "messages_sent", "messages_dropped", "turns", "actuations"):
        assert outcome.metrics[key] == expected.metrics[key], key


def test_a_checkpoint_pickles_the_compiled_runtime_whole(tmp_path: Path) -> None:
    """The state is the runtime's own object graph (Cython's pickling of the
    extension types, no hand list): module by module, the restored roles, move
    counts and endpoints equal the saved ones, and the world is shared."""
    s = scenario("asynchronous")
    sim = s.to_simulation()
    sim.checkpoints = Checkpoints(tmp_path / "c", 10, s)
    asyncio.run(sim.run(should_stop=stop_at(30, sim)))
    state = read_checkpoint(tmp_path / "c").state()
    rt = state["runtime"]
    assert type(rt) is type(sim.runtime)
    assert rt.t == sim.runtime.t == 30 and rt.world.sum_x == sim.world.sum_x
    assert rt.authority.world is rt.world and rt.ctx._rt is rt

    def seen(m) -> tuple:
        return m.role.state(), m.moves, m.ticks, m.until, repr(m.ep)

    assert [seen(m) for m in rt.modules] == [seen(m) for m in sim.runtime.modules]
    streams = rt.policy.STREAMS
    assert [[rt.policy.counter(k, m.id) for k in streams] for m in rt.modules] == [
        [sim.runtime.policy.counter(k, m.id) for k in streams] for m in sim.runtime.modules
    ]
    assert any(rt.policy.counter("messages", m.id) for m in rt.modules)


def test_a_killed_run_resumes_from_its_part_file_to_the_same_trace(tmp_path: Path) -> None:
    """SIGKILL (nothing can be written then): the trace's ``.part`` file and the last
    checkpoint are left; ``robomotion run --resume`` continues them to the trace of
    the run never stopped."""
    args = ["run", "--size", "12", "--model", "synchronous", "--json"]
    whole = tmp_path / "whole.jsonl"
    assert runner.invoke(app, [*args, "--trace", str(whole)]).exit_code == 0
    trace, ck = tmp_path / "t.jsonl", tmp_path / "t.ck"
    script = Path(sys.executable).with_name("robomotion")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "cli.app"]
    proc = subprocess.Popen(
        [*command, *args, "--trace", str(trace), "--checkpoint-every", "15",
         "--checkpoint", str(ck)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not ck.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if proc.returncode == 0:  # pragma: no cover - the machine ran the whole run first
        pytest.skip("the run ended before it could be killed")
    assert Path(str(trace) + ".part").exists() and not trace.exists()
    result = runner.invoke(app, ["run", "--resume", str(ck), "--json"])
    assert result.exit_code == 0, result.output
    assert trace_hash(trace) == trace_hash(whole)
    assert not Path(str(trace) + ".part").exists()


def _checkpointed(tmp_path: Path) -> tuple[Path, Path]:
    trace, ck = tmp_path / "t.jsonl", tmp_path / "t.ck"
    result = runner.invoke(
        app,
        ["run", "--size", "4", "--trace", str(trace), "--checkpoint-every", "10",
         "--checkpoint", str(ck), "--json"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    return trace, ck


def refusal(*args: str) -> str:
    result = runner.invoke(app, ["run", *args])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robomotion: ")
    return lines[0]


def test_a_checkpoint_of_another_scenario_is_refused(tmp_path: Path) -> None:
    """Resuming with another seed (or size, or model) names the difference."""
    _, ck = _checkpointed(tmp_path)
    message = refusal("--resume", str(ck), "--seed", "9")
    assert "a checkpoint of another scenario" in message and "run.seed: 1" in message


def test_a_checkpoint_of_another_version_is_refused(tmp_path: Path) -> None:
    """Written by other code (its version stamp differs): refused before unpickling."""
    _, ck = _checkpointed(tmp_path)
    data = ck.read_bytes()
    header_end = data.index(b"\n", len(MAGIC))
    header = json.loads(data[len(MAGIC) : header_end])
    header["code"] = "0123456789abcdef"
    ck.write_bytes(MAGIC + json.dumps(header).encode() + data[header_end:])
    assert "written by another version of robomotion" in refusal("--resume", str(ck))


def test_a_file_that_is_not_a_checkpoint_is_refused(tmp_path: Path) -> None:
    """Not one, missing, a directory, or a damaged payload: one line each."""
    trace, ck = _checkpointed(tmp_path)
    assert "not a robomotion checkpoint" in refusal("--resume", str(trace))
    assert "no such checkpoint" in refusal("--resume", str(tmp_path / "nope"))
    assert "is a directory" in refusal("--resume", str(tmp_path))
    data = ck.read_bytes()
    ck.write_bytes(data[: len(data) - 40])
    assert "the saved state is damaged" in refusal("--resume", str(ck))


def test_a_trace_changed_since_the_checkpoint_is_refused(tmp_path: Path) -> None:
    """The resumed run would continue another trace: refused, the trace left alone."""
    trace, ck = _checkpointed(tmp_path)
    text = trace.read_text().replace('"seed":1', '"seed":2', 1)
    trace.write_text(text)
    assert "no longer the one written up to step" in refusal("--resume", str(ck))
    assert trace.read_text() == text


def test_checkpoint_options_are_checked_before_the_run(tmp_path: Path) -> None:
    """A bad interval, or a path without an interval: usage errors."""
    assert "--checkpoint-every: must be an integer >= 1" in refusal("--checkpoint-every", "0")
    assert "give --checkpoint-every" in refusal("--checkpoint", str(tmp_path / "c"))
    assert "is not a regular file" in refusal(
        "--checkpoint-every", "5", "--checkpoint", "/dev/null"
    )
    assert "cannot be resumed" in refusal("--checkpoint-every", "5", "--model", "wallclock")


def test_a_steered_run_with_a_binary_trace_resumes_to_the_same_trace(tmp_path: Path) -> None:
    """The controller (its queue of requests, what each tunnel acknowledged) and the
    binary trace's encoder are part of the checkpoint: a reversed run with a ``.rmt``
    trace, stopped after its first reversal and before its second, resumes to the
    bytes of the run never stopped."""
    path = tmp_path / "reverse.toml"
    path.write_text(
        (Path(__file__).resolve().parent.parent / "configs" / "reverse.toml").read_text()
        + "\n[faults]\ndrop = 0.1\n"
    )
    s = load_scenario(path)
    whole = tmp_path / "whole.rmt"
    expected = asyncio.run(s.to_simulation(trace_path=whole).run())
    assert expected.metrics["reached"] and len(expected.metrics["control"]) == 2

    stopped = tmp_path / "stopped.rmt"
    ck_path = tmp_path / "run.checkpoint"
    sim = s.to_simulation(trace_path=stopped)
    sim.checkpoints = Checkpoints(ck_path, 15, s)
    first = asyncio.run(sim.run(should_stop=stop_at(35, sim)))
    assert first.interrupted
    again = resume(read_checkpoint(ck_path), s)
    outcome = asyncio.run(again.run())
    assert stopped.read_bytes() == whole.read_bytes()
    assert outcome.metrics["control"] == expected.metrics["control"]
