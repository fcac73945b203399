"""Shared fixtures of the core suite: the execution models, and running a whole simulation.

Each test still builds its own little world inline; this file only holds what would otherwise be
repeated word for word: the list of reproducible execution models (the whole runtime suite runs
once per model through the ``model`` fixture, as pykka's does once per runtime) and a helper that
drives a :class:`~robomotion_actors.runs.sim.Simulation` to its end from synchronous test code.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

import pytest

from robomotion_actors.runs.builders import Layout
from robomotion_actors.runs.sim import Outcome, Simulation

# The three models whose runs are deterministic (SPEC 4); wall-clock time is not.
MODELS = ("serial", "synchronous", "asynchronous")


@pytest.fixture(params=MODELS)
def model(request: pytest.FixtureRequest) -> str:
    """Each reproducible execution model in turn."""
    return request.param


@pytest.fixture(scope="session")
def simulate() -> Callable[..., tuple[Simulation, Outcome]]:
    """Build a simulation of a layout and run it to its end: ``simulate(layout, **options)``."""

    def run(layout: Layout, **options: Any) -> tuple[Simulation, Outcome]:
        sim = Simulation(layout, **options)
        return sim, asyncio.run(sim.run())

    return run
