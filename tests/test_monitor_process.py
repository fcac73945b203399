"""The invariant checks in a process of their own (checks/monitors/process.py).

The run must be the same one: the same violations in the same order, the same
metrics and trace bytes, whichever way the checks run; and the child process is
stopped on every path (the end, an interrupted run, an error, the child dying).
"""

from __future__ import annotations

import asyncio
import os
import signal
import time

import pytest

from robomotion_actors.checks.monitors import InvariantMonitor
from robomotion_actors.checks.monitors.process import MonitorError, MonitorProcess
from robomotion_actors.physics.lattice import pack
from robomotion_actors.runs import sim as sim_module
from robomotion_actors.runs.scenario import Scenario
from robomotion_actors.runs.sim import MEASURED

# Waterflow with lost turns breaks connectivity and stability often (README: "Waterflow
# under faults"): a run with many violations of both kinds, found at many steps.
FAULTY = {
    "algorithm": "waterflow",
    "convex_transitions": True,
    "world": {"shape": "cube", "size": 6},
    "run": {"model": "serial", "seed": 1, "monitor_every": 1},
    "faults": {"skip_turn": 0.2},
}


def gone(pid: int) -> bool:
    """Whether process ``pid`` no longer exists (reaped, not a zombie)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def run(data: dict, tmp_path, name: str, process: bool, **kw):
    scenario = Scenario.from_dict(data, "test")
    trace = tmp_path / f"{name}.jsonl"
    sim = scenario.to_simulation(trace_path=trace)
    sim.monitor_process = process
    should_stop = kw.pop("should_stop", None)
    outcome = asyncio.run(sim.run(should_stop=should_stop))
    return sim, outcome, trace.read_bytes()


def determined(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in MEASURED}


def test_a_run_with_violations_finds_the_same_ones_in_a_monitor_process(tmp_path) -> None:
    local, here, trace_here = run(FAULTY, tmp_path, "local", process=False)
    remote, there, trace_there = run(FAULTY, tmp_path, "remote", process=True)
    assert isinstance(local.monitor, InvariantMonitor)
    assert isinstance(remote.monitor, MonitorProcess)
    kinds = {v.kind for v in here.violations}
    assert {"connectivity", "stability"} <= kinds  # the case tests something
    assert there.violations == here.violations
    assert determined(there.metrics) == determined(here.metrics)
    assert trace_there == trace_here
    assert not remote.monitor.running and gone(remote.monitor.pid)


def test_an_interrupted_run_reports_the_checks_made_and_stops_the_process(tmp_path) -> None:
    def stop_at(k):
        calls = iter(range(10**9))
        return lambda: next(calls) >= k

    _, here, trace_here = run(FAULTY, tmp_path, "local", False, should_stop=stop_at(80))
    remote, there, trace_there = run(FAULTY, tmp_path, "remote", True, should_stop=stop_at(80))
    assert there.interrupted and here.interrupted
    assert there.violations == here.violations
    assert 0 < len(here.violations) < 84  # (84 in the whole run of 151 steps)
    assert trace_there == trace_here
    assert gone(remote.monitor.pid)


def test_a_failing_run_stops_the_monitor_process(tmp_path) -> None:
    scenario = Scenario.from_dict(FAULTY, "test")
    seen = []

    def progress(t, far):
        seen.append(sim.monitor.pid)
        if t == 5:
            raise RuntimeError("boom")

    sim = scenario.to_simulation(progress=progress)
    sim.monitor_process = True
    with pytest.raises(RuntimeError, match="boom"):
        asyncio.run(sim.run())
    assert seen and gone(seen[0])


def test_a_monitor_process_that_dies_fails_the_run_in_one_line(tmp_path) -> None:
    scenario = Scenario.from_dict(FAULTY, "test")

    def progress(t, far):
        if t == 3:
            os.kill(sim.monitor.pid, signal.SIGKILL)
            time.sleep(0.2)

    sim = scenario.to_simulation(progress=progress)
    sim.monitor_process = True
    with pytest.raises(MonitorError, match="monitor process"):
        asyncio.run(sim.run())
    assert gone(sim.monitor.pid)


def test_a_world_broken_on_purpose_is_caught_in_the_process_as_in_place() -> None:
    # A row of 4 modules on the ground; then module 3 duplicated, module 1 removed
    # (the row cut in two), and a module hung in the air: all three invariants fail.
    def world():
        return {pack(x, 0, 0): x for x in range(4)}

    changes = [
        {pack(5, 0, 0): 3},  # module 3 in two cells
        {pack(1, 0, 0): None},  # module 1 gone: cut off, and lost
        {pack(7, 0, 3): 1},  # module 1 back, in the air and alone
    ]
    local_occ, remote_occ = world(), world()
    local = InvariantMonitor(local_occ, 4)
    remote = MonitorProcess(remote_occ, 4)
    try:
        expected = list(local.initial_check())
        remote.initial_check()
        for step, change in enumerate(changes, 1):
            for occ in (local_occ, remote_occ):
                for cell, mid in change.items():
                    if mid is None:
                        del occ[cell]
                    else:
                        occ[cell] = mid
            expected += local.check(step, set(change))
            assert remote.check(step, set(change)) == []  # (the verdicts come at the end)
        assert {v.kind for v in expected} == {"conservation", "connectivity", "stability"}
        assert remote.finish() == expected
    finally:
        remote.close()
    assert gone(remote.pid)


def test_large_robots_check_in_a_process_unless_checkpointed(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(sim_module, "MONITOR_PROCESS_MODULES", 200)
    scenario = Scenario.from_dict({"world": {"shape": "cube", "size": 6}}, "test")  # 216
    monitor = scenario.to_simulation()._new_monitor()
    try:
        assert isinstance(monitor, MonitorProcess) is ((os.cpu_count() or 1) > 1)
    finally:
        if isinstance(monitor, MonitorProcess):
            monitor.close()
    checkpointed = scenario.to_simulation()
    checkpointed.checkpoints = object()  # any checkpoint writer
    assert isinstance(checkpointed._new_monitor(), InvariantMonitor)
    small = Scenario.from_dict({"world": {"shape": "cube", "size": 4}}, "test").to_simulation()
    assert isinstance(small._new_monitor(), InvariantMonitor)


def test_the_metrics_split_the_cpu_between_the_simulation_and_its_checks(tmp_path) -> None:
    """``cpu_seconds`` is the simulation's process, ``checks_cpu_seconds`` the checks'
    process (None when they ran in the simulation's); both are measured, not in the trace."""
    data = {**FAULTY, "faults": {}, "run": {**FAULTY["run"], "max_steps": 30}}
    _, here, trace_here = run(data, tmp_path, "local", process=False)
    _, there, trace_there = run(data, tmp_path, "remote", process=True)
    assert here.metrics["cpu_seconds"] > 0 and here.metrics["checks_cpu_seconds"] is None
    assert there.metrics["cpu_seconds"] > 0 and there.metrics["checks_cpu_seconds"] > 0
    assert {"cpu_seconds", "checks_cpu_seconds"} <= MEASURED
    assert b"cpu_seconds" not in trace_here and trace_there == trace_here
