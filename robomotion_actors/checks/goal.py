"""What a run is measured against, read from its trace header's scenario alone.

``expectations(scenario, n)`` is the one place that says, for the scenario a trace
header records, how far the robot must go (``goal``, SPEC 7's ``D``), how the
distance travelled is measured from the replayed cells, and whether invariant
violations are a result (a baseline) or a failure (Robomotion).  A scenario that
defines distance along a route (reversal, turns) or another algorithm extends it
here, and ``verify`` follows.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


class ScenarioUnreadable(ValueError):
    """The header's scenario does not say what ``verify`` needs (the message says what)."""


@dataclass(frozen=True)
class Expectations:
    """The measure of one run: goal ``D`` in units along ``+x``, over ``n`` modules
    (``None``: a run with no goal, which runs to its step limit and never reaches one)."""

    goal: int | None
    n: int
    algorithm: str = "robomotion"
    monitor_every: int = 1

    @property
    def violations_allowed(self) -> bool:
        """A baseline's violations are counted, not failed (SPEC 3); Robomotion has none."""
        return self.algorithm != "robomotion"

    def allows(self, kind: str) -> bool:
        """May a run of this algorithm have violations of ``kind`` and still be a result?
        A baseline's stability violations are its result (how often a gravity-blind flow
        breaks the force limit); a robot that falls apart or loses modules is not."""
        return self.violations_allowed and kind == "stability"

    def progress(self, sum_x: int, start_sum_x: int) -> int:
        """Distance travelled times ``n`` (an integer, so "reached" is exact)."""
        return sum_x - start_sum_x

    def distance(self, sum_x: int, start_sum_x: int) -> float:
        """Distance travelled (SPEC 7): the mean ``x`` now minus the mean at step 0."""
        return self.progress(sum_x, start_sum_x) / self.n

    def reached(self, sum_x: int, start_sum_x: int) -> bool:
        """Whether the distance travelled is at least the goal."""
        if self.goal is None:
            return False
        return self.progress(sum_x, start_sum_x) >= self.goal * self.n


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def expectations(scenario: Mapping[str, Any], n: int) -> Expectations:
    """The expectations of a trace whose header records ``scenario`` and whose init has
    ``n`` modules; ``ScenarioUnreadable`` if the scenario does not say them."""
    run = scenario.get("run")
    if not isinstance(run, Mapping):
        raise ScenarioUnreadable('the header\'s scenario has no "run" table')
    goal = run.get("goal")
    if goal is not None and (not _int(goal) or goal < 1):
        raise ScenarioUnreadable(f"the header's scenario has no valid goal (run.goal = {goal!r})")
    every = run.get("monitor_every", 1)
    if not _int(every) or every < 0:
        raise ScenarioUnreadable(f"run.monitor_every must be an integer >= 0, got {every!r}")
    algorithm = scenario.get("algorithm", "robomotion")
    if not isinstance(algorithm, str):
        raise ScenarioUnreadable(f"algorithm must be a string, got {algorithm!r}")
    return Expectations(goal=goal, n=n, algorithm=algorithm, monitor_every=every)
