"""Determinism is designed in (SPEC 4): one seed and one scenario give one trace, byte for byte,
in the serial, synchronous and virtual-time asynchronous models."""

from __future__ import annotations

import heapq
import json
import os
import subprocess
import sys
import textwrap

import pytest

from robomotion_actors.output.trace import read_trace, trace_hash
from robomotion_actors.runs.builders import cube
from robomotion_actors.runtime import MODELS, AsynchronousRuntime
from robomotion_actors.runtime.asynchronous import TURN
from robomotion_actors.transport import Faults, InProcessTransport

SCENARIO = {"name": "cube4", "size": 4}


def traced(simulate, path, model, seed, **options) -> str:
    """Run a cube of side 4 to its goal, writing a trace; return the trace's hash."""
    _, out = simulate(
        cube(4), model=model, seed=seed, goal=3, trace_path=str(path), scenario=SCENARIO, **options
    )
    assert out.metrics["reached"]
    return trace_hash(path)


def test_the_same_seed_gives_the_same_trace_bytes(model, simulate, tmp_path):
    """Two runs of one scenario and one seed write identical traces."""
    first = traced(simulate, tmp_path / "a.jsonl", model, 5)
    second = traced(simulate, tmp_path / "b.jsonl", model, 5)
    assert first == second
    assert (tmp_path / "a.jsonl").read_bytes() == (tmp_path / "b.jsonl").read_bytes()


@pytest.mark.parametrize("model", ["serial", "asynchronous"])
def test_different_seeds_give_different_traces(model, simulate, tmp_path):
    """The seed drives the order of turns (serial) or the clocks and latencies (asynchronous)."""
    hashes = {traced(simulate, tmp_path / f"{seed}.jsonl", model, seed) for seed in (1, 2, 3)}
    assert len(hashes) == 3


def test_the_trace_records_the_seed_and_scenario(simulate, tmp_path):
    """The header carries what is needed to reproduce the run."""
    path = tmp_path / "t.jsonl"
    traced(simulate, path, "serial", 17)
    header = next(iter(read_trace(path)))
    assert header["type"] == "header" and header["seed"] == 17
    assert header["scenario"] == SCENARIO


def test_the_synchronous_model_gives_the_same_trace_over_the_wire_codec(simulate, tmp_path):
    """Envelopes encoded and decoded by the msgpack codec, as on a network, change nothing."""
    plain = traced(simulate, tmp_path / "plain.jsonl", "synchronous", 8)
    wire = traced(
        simulate,
        tmp_path / "wire.jsonl",
        "synchronous",
        8,
        runtime_options={"transport": InProcessTransport(encode=True)},
    )
    assert plain == wire


def test_the_trace_does_not_depend_on_the_interpreters_hash_seed(tmp_path):
    """Two processes with different PYTHONHASHSEED write the same traces in every model."""
    script = textwrap.dedent(
        """
        import asyncio, json, sys
        from robomotion_actors.runs.builders import cube
        from robomotion_actors.runs.sim import Simulation
        from robomotion_actors.output.trace import trace_hash
        out = {}
        for model in ("serial", "synchronous", "asynchronous"):
            path = f"{sys.argv[1]}-{model}.jsonl"
            asyncio.run(Simulation(cube(4), model=model, seed=4, goal=3, trace_path=path).run())
            out[model] = trace_hash(path)
        print(json.dumps(out))
        """
    )
    results = []
    for hash_seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        done = subprocess.run(
            [sys.executable, "-c", script, str(tmp_path / hash_seed)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
            timeout=120,
        )
        results.append(json.loads(done.stdout))
    assert results[0] == results[1]


def test_every_model_replays_the_same_moves_step_for_step(model, simulate, tmp_path):
    """Not only the bytes: the step records themselves come out equal, one by one."""

    def steps(name):
        path = tmp_path / name
        traced(simulate, path, model, 6)
        return [r for r in read_trace(path) if r["type"] == "step"]

    first, second = steps("x.jsonl"), steps("y.jsonl")
    assert first and first == second


class _HeapOnly(AsynchronousRuntime):
    """The asynchronous model as a plain discrete-event loop: every turn and message
    goes through the ``(time, sequence)`` heap.  The reference for the runtime's
    shortcut: the queue of turns due now."""

    def wake(self, m) -> None:
        if self._scheduled[m.id]:
            return
        self._scheduled[m.id] = 1
        when = max(self._next_ok[m.id], self.now, float(m.until))
        self._seq += 1
        heapq.heappush(self._heap, (when, self._seq, TURN, m.id))

    async def advance(self):
        self.t = t = self.t + 1
        self.authority.begin_step(t)
        heap = self._heap
        while heap and heap[0][0] <= t:
            event = heapq.heappop(heap)
            self.now = event[0]
            if event[2] == TURN:
                mid = event[3]
                self._scheduled[mid] = 0
                self._next_ok[mid] = self.now + self._period[mid]
                self.turn(self.modules[mid])
            else:
                self.deliver(*event[3:])
        self.now = float(t)
        self.authority.end_step(t)
        return self.authority.moves


@pytest.mark.parametrize(
    ("latency", "faults"),
    [
        ((0.05, 0.5), {}),
        ((0.0, 0.0), {}),  # every message lands at the instant it is sent: ties everywhere
        (
            (0.0, 0.0),
            {"drop": 0.2, "duplicate": 0.1, "delay_max": 2, "skip_turn": 0.2, "pause": 0.05,
             "pause_max": 3},
        ),
        ((0.3, 0.3), {"drop": 0.1, "move_delay_max": 2}),
    ],
)
def test_the_asynchronous_shortcuts_keep_the_plain_event_order(
    latency, faults, simulate, tmp_path, monkeypatch
):
    """The asynchronous runtime gives the trace of the plain heap loop, byte for byte,
    also when many events fall on one instant."""
    options = {
        "model": "asynchronous",
        "seed": 3,
        "goal": 3,
        "faults": Faults(**faults),
        "runtime_options": {"latency": latency},
    }
    _, fast = simulate(cube(4), trace_path=str(tmp_path / "fast.jsonl"), **options)
    monkeypatch.setitem(MODELS, "asynchronous", _HeapOnly)
    sim, plain = simulate(cube(4), trace_path=str(tmp_path / "plain.jsonl"), **options)
    assert type(sim.runtime) is _HeapOnly
    assert fast.metrics["steps"] == plain.metrics["steps"]
    assert trace_hash(tmp_path / "fast.jsonl") == trace_hash(tmp_path / "plain.jsonl")
