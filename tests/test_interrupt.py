"""Ctrl-C and SIGTERM stop ``robomotion run`` at the next step boundary, at any
moment, start-up included: real signals sent to a real process."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from robomotion_actors.output.trace import read_trace


def robomotion() -> list[str]:
    script = Path(sys.executable).with_name("robomotion")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "from cli.entry import main; main()"]


def catches_sigterm(pid: int) -> bool:
    """Has the process installed a handler for SIGTERM yet?  (The console script's
    first act; before it, Python itself is still starting and no code of ours runs.)"""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(caught.split()[1], 16) >> (signal.SIGTERM - 1) & 1)


@contextmanager
def started(args: list[str]) -> Iterator[subprocess.Popen[str]]:
    """The command, once its own code runs; killed and reaped on every path."""
    proc = subprocess.Popen(
        [*robomotion(), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 30
        while not catches_sigterm(proc.pid) and proc.poll() is None:
            assert time.monotonic() < deadline, "the command never started"
            time.sleep(0.001)
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


def finish(proc: subprocess.Popen[str]) -> tuple[str, str]:
    return proc.communicate(timeout=120)


def wait_until_running(trace: Path) -> None:
    """Wait until the run has begun (its trace's ``.part`` file is open), and a
    little more: it is then inside its steps."""
    part = Path(str(trace) + ".part")
    deadline = time.monotonic() + 60
    while not part.exists():
        assert time.monotonic() < deadline, "the run never began"
        time.sleep(0.01)
    time.sleep(0.5)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_mid_run_writes_the_trace_and_metrics_so_far_marked_incomplete(
    tmp_path: Path, sig: signal.Signals
) -> None:
    """The trace ends with an ``end`` record saying ``"incomplete": true`` with the
    metrics so far, the metrics file says so too; exit 128 + the signal, one line."""
    trace, metrics = tmp_path / "t.jsonl", tmp_path / "m.json"
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'[world]\nsize = 14\n[output]\njson = "{metrics}"\n')
    with started(["run", str(scenario), "--trace", str(trace)]) as proc:
        wait_until_running(trace)
        proc.send_signal(sig)
        _, stderr = finish(proc)
    assert proc.returncode == 128 + sig, stderr
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1].startswith(f"robomotion: interrupted ({sig.name})")
    assert not Path(str(trace) + ".part").exists()
    records = list(read_trace(trace))
    end = records[-1]
    assert end["type"] == "end" and end["incomplete"] is True
    steps = [r["t"] for r in records if r["type"] == "step"]
    assert end["t"] >= max(steps, default=0) and not end["metrics"]["reached"]
    assert end["metrics"]["steps"] == end["t"] and records[1]["type"] == "init"
    written = json.loads(metrics.read_text())
    assert written["incomplete"] is True and written["steps"] == end["t"]


@pytest.mark.slow
def test_a_signal_at_any_moment_of_start_up_or_run_never_gives_a_traceback(
    tmp_path: Path,
) -> None:
    """From the first instant the command's code runs, through its imports, the
    building of the robot and the run: one line (or the finished run), never a
    traceback, never a half-written file."""
    for i, delay in enumerate((0.0, 0.02, 0.08, 0.15, 0.3, 0.6, 1.0, 1.6)):
        sig = (signal.SIGINT, signal.SIGTERM)[i % 2]
        trace = tmp_path / f"t{i}.jsonl"
        with started(["run", "--size", "12", "--trace", str(trace)]) as proc:
            time.sleep(delay)
            proc.send_signal(sig)
            _, stderr = finish(proc)
        assert "Traceback" not in stderr, (delay, stderr)
        # A signal that comes after the command has finished its work and given back the
        # default handlers (a loaded machine, the last delay) ends the process by default:
        # then the trace is there, whole and complete.
        late = proc.returncode == -sig and trace.exists()
        assert proc.returncode in (0, 128 + sig) or late, (delay, proc.returncode, stderr)
        assert not Path(str(trace) + ".part").exists()
        if proc.returncode > 0:
            assert len(stderr.strip().splitlines()) == 1, (delay, stderr)
        if trace.exists():  # stopped after the run began: a whole trace, its end marked
            end = list(read_trace(trace))[-1]
            assert end["type"] == "end"
            assert end.get("incomplete", False) == (proc.returncode > 0)


def test_a_second_ctrl_c_stops_at_once_and_writes_nothing(tmp_path: Path) -> None:
    """For a user who will not wait for the step to end: no half file either."""
    trace = tmp_path / "t.jsonl"
    with started(["run", "--size", "14", "--trace", str(trace)]) as proc:
        wait_until_running(trace)
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGINT)
        _, stderr = finish(proc)
    assert proc.returncode == 130
    assert "Traceback" not in stderr
    assert not Path(str(trace) + ".part").exists()
    # The first signal may already have ended the run at its step boundary.
    if trace.exists():
        assert list(read_trace(trace))[-1]["incomplete"] is True
