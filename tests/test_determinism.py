"""Determinism is designed in (SPEC 4): one seed and one scenario give one trace, byte for byte,
in the serial, synchronous and virtual-time asynchronous models."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from robomotion_actors.builders import cube
from robomotion_actors.trace import read_trace, trace_hash
from robomotion_actors.transport import InProcessTransport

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
        from robomotion_actors.builders import cube
        from robomotion_actors.sim import Simulation
        from robomotion_actors.trace import trace_hash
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
