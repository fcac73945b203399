"""Start the authority and the hosts of a run as local processes, and stop
every one of them on every path: success, failure, a death, Ctrl-C.

:class:`Processes` is the nursery: whatever it started, it ends (SIGTERM to the
process group, then SIGKILL after a grace period), and it tells which process
failed first, in one line.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from ..runs.scenario import Scenario
from ..transport.zenoh import KEY_ENV, FabricError

GRACE = 2.0  # seconds between SIGTERM and SIGKILL when stopping
SETTLE = 0.5  # after a first failure, how long the others get to exit on their own


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Processes:
    """The processes of one run, each in its own process group."""

    def __init__(self, logs: Path) -> None:
        self.logs = logs
        self.procs: dict[str, subprocess.Popen] = {}
        self.order: list[str] = []

    def start(self, name: str, argv: list[str], env: dict[str, str]) -> subprocess.Popen:
        err = open(self.logs / f"{name}.err", "wb")  # noqa: SIM115 - closed when it exits
        try:
            p = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=err,
                env=env,
                start_new_session=True,  # Ctrl-C reaches us; we stop them
            )
        finally:
            err.close()
        self.procs[name] = p
        self.order.append(name)
        return p

    def last_line(self, name: str) -> str:
        try:
            lines = (self.logs / f"{name}.err").read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        for line in reversed(lines):
            if line.startswith("robomotion: "):
                return line[len("robomotion: ") :]
        return lines[-1] if lines else ""

    def stop(self) -> None:
        """End every process still running: SIGTERM, then SIGKILL after ``GRACE``."""
        running = [p for p in self.procs.values() if p.poll() is None]
        for p in running:
            _signal_group(p, signal.SIGTERM)
        deadline = time.monotonic() + GRACE
        for p in running:
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal_group(p, signal.SIGKILL)
                p.wait()
        for p in self.procs.values():  # anything they left in their groups
            _signal_group(p, signal.SIGKILL)


def _signal_group(p: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(p.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _exit_text(rc: int) -> str:
    if rc < 0:
        try:
            return f"was killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"was killed by signal {-rc}"
    return f"exited with status {rc}"


def run_local(
    scenario: Scenario,
    n_hosts: int,
    *,
    trace_path: str | None = None,
    python: str = sys.executable,
    on_start: Any = None,
    should_stop: Any = None,
) -> dict[str, Any]:
    """Run ``scenario`` over Zenoh with the authority and ``n_hosts`` hosts as local
    processes; the authority's result document.  :class:`FabricError` (one line
    naming the process) if any of them fails; ``KeyboardInterrupt`` once
    ``should_stop()`` answers yes (a Ctrl-C recorded by the caller); nothing is
    left running, on every path."""
    if n_hosts < 1:
        raise FabricError(f"--hosts must be at least 1, got {n_hosts}")
    z = scenario.zenoh
    run_id = z.run_id or secrets.token_hex(6)
    listen = z.listen or [f"tcp/127.0.0.1:{free_port()}"]
    connect = z.connect or listen
    env = dict(os.environ)
    common: list[str] = ["--run-id", run_id, "--mode", z.mode]
    if z.config:
        common += ["--config", z.config]
    if z.key_file:
        common += ["--key-file", z.key_file]
    else:
        env[KEY_ENV] = secrets.token_hex(32)
    cli = [python, "-m", "cli.app", "serve"]
    with tempfile.TemporaryDirectory(prefix="robomotion-zenoh-") as tmp:
        d = Path(tmp)
        (d / "scenario.json").write_text(
            json.dumps(scenario.model_dump(mode="json", by_alias=True))
        )
        result = d / "result.json"
        argv = [*cli, "authority", str(d / "scenario.json"), "--hosts", str(n_hosts)]
        argv += [*common, "--result", str(result), "--join-timeout", str(z.join_timeout)]
        for e in listen:
            argv += ["--listen", e]
        if z.connect:
            for e in z.connect:
                argv += ["--connect", e]
        if trace_path is not None:
            argv += ["--trace", os.fspath(trace_path)]
        procs = Processes(d)
        try:
            procs.start("authority", argv, env)
            for i in range(n_hosts):
                h = [*cli, "host", "--shard", f"{i + 1}/{n_hosts}", *common]
                h += ["--join-timeout", str(z.join_timeout), "--listen", "tcp/127.0.0.1:0"]
                for e in connect:
                    h += ["--connect", e]
                procs.start(f"h{i + 1}", h, env)
            if on_start is not None:
                on_start(procs)
            _watch(procs, n_hosts, should_stop)
            try:
                return json.loads(result.read_text())
            except (OSError, ValueError) as e:
                raise FabricError(f"the authority left no result: {e}") from None
        finally:
            procs.stop()


def _name(who: str, n_hosts: int, p: subprocess.Popen) -> str:
    if who == "authority":
        return f"the authority (pid {p.pid})"
    return f"host {who[1:]}/{n_hosts} (pid {p.pid})"


def _watch(procs: Processes, n_hosts: int, should_stop: Any = None) -> None:
    """Until every process has exited; :class:`FabricError` at the first failure,
    ``KeyboardInterrupt`` when ``should_stop()`` says so."""
    while True:
        if should_stop is not None and should_stop():
            raise KeyboardInterrupt
        codes = {n: p.poll() for n, p in procs.procs.items()}
        failed = [
            n
            for n in procs.order
            if codes[n] is not None and not (codes[n] == 0 or (n == "authority" and codes[n] == 1))
        ]
        if failed:
            deadline = time.monotonic() + SETTLE
            while time.monotonic() < deadline and any(
                p.poll() is None for p in procs.procs.values()
            ):
                time.sleep(0.01)
            codes = {n: p.poll() for n, p in procs.procs.items()}
            killed = [n for n in procs.order if codes[n] is not None and codes[n] < 0]
            culprit = killed[0] if killed else failed[0]
            p = procs.procs[culprit]
            if killed or not procs.last_line(culprit):
                raise FabricError(f"{_name(culprit, n_hosts, p)} {_exit_text(codes[culprit])}")
            raise FabricError(f"{_name(culprit, n_hosts, p)}: {procs.last_line(culprit)}")
        if all(c is not None for c in codes.values()):
            return
        time.sleep(0.01)


def zenoh_outcome(
    scenario: Scenario, n_hosts: int, *, trace_path: str | None = None, should_stop: Any = None
):
    """:func:`run_local`, as the in-process run's ``Outcome`` (plus ``fabric``: the
    figures of the fabric itself)."""
    from ..checks.monitors import Violation
    from ..runs.sim import Outcome

    if scenario.run.model not in ("synchronous", "wallclock"):
        raise FabricError(
            f"run.model (--model): --transport zenoh runs the synchronous model (the "
            f"in-process trace exactly) or wallclock, not {scenario.run.model}"
        )
    doc = run_local(scenario, n_hosts, trace_path=trace_path, should_stop=should_stop)
    outcome = Outcome(
        doc["metrics"],
        [Violation(v[0], v[1], tuple(v[2]), v[3]) for v in doc["violations"]],
        doc["deadlock"],
    )
    outcome.fabric = doc["zenoh"]  # type: ignore[attr-defined]
    return outcome
