"""What a run is measured against, read from its trace header's scenario alone.

``expectations(scenario, n)`` is the one place that says, for the scenario a trace
header records, how far the robot must go (``goal``, SPEC 7's ``D``), how the
distance travelled is measured from the replayed cells, and whether invariant
violations are a result (a baseline) or a failure (Robomotion).  A scenario that
defines distance along a route (reversal, turns) or another algorithm extends it
here, and ``verify`` follows.

A route (the header's ``route``: legs of a direction ``+x``, ``-x``, ``+y`` or
``-y`` and a length) is measured as README's steering section defines it, with
this module's own code: leg 1 starts at the centre of mass of step 0; a leg is
done at the first step at which the centre of mass has come its length along the
leg's direction from where the leg started; the next leg starts at that step's
centre of mass.  The distance travelled is the lengths of the legs done plus the
progress on the current leg (after the last: all but the last, plus the progress
on the last); the goal is the sum of the lengths.  Without a route the goal is
the one leg ``+x`` of ``run.goal`` units, which is SPEC 7's measure.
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
    route: tuple[tuple[str, int], ...] = ()  # the legs (direction, length); () : none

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

    def tracker(self, sum_x: int, sum_y: int) -> Tracker:
        """Follows a replay step by step from the sums of coordinates at step 0."""
        return Tracker(self, sum_x, sum_y)


_AXIS_SIGN = {"+x": (0, 1), "-x": (0, -1), "+y": (1, 1), "-y": (1, -1)}


class Tracker:
    """How far a replayed run has come, fed the sums of the modules' ``x`` and ``y``
    (``n`` times the centre of mass) at the end of every step, in order."""

    def __init__(self, expect: Expectations, sum_x: int, sum_y: int) -> None:
        self.expect = expect
        self.start = (sum_x, sum_y)  # where the current leg began
        self.now = (sum_x, sum_y)
        self.x0 = sum_x
        self.done: list[int] = []  # the step at which each leg was done
        self.reached_at: int | None = None

    def _leg(self) -> tuple[int, int, int]:
        legs = self.expect.route
        direction, length = legs[min(len(self.done), len(legs) - 1)]
        axis, sign = _AXIS_SIGN[direction]
        return axis, sign, length

    def _along(self) -> int:
        axis, sign, _ = self._leg()
        return sign * (self.now[axis] - self.start[axis])

    def see(self, t: int, sum_x: int, sum_y: int) -> bool:
        """Take step ``t``; whether the goal is reached at this step (first time only)."""
        self.now = (sum_x, sum_y)
        if self.reached_at is not None:
            return False
        e = self.expect
        if not e.route:
            if e.reached(sum_x, self.x0):
                self.reached_at = t
                return True
            return False
        _, _, length = self._leg()
        if self._along() >= length * e.n:
            self.done.append(t)
            if len(self.done) == len(e.route):
                self.reached_at = t
                return True
            self.start = self.now
        return False

    @property
    def distance(self) -> float:
        e = self.expect
        if not e.route:
            return e.distance(self.now[0], self.x0)
        before = sum(length for _, length in e.route[: min(len(self.done), len(e.route) - 1)])
        return before + self._along() / e.n

    def legs(self) -> list[dict[str, Any]]:
        """The route's legs with the step each was done (``None``: not done)."""
        return [
            {
                "direction": d,
                "length": length,
                "done_at": self.done[i] if i < len(self.done) else None,
            }
            for i, (d, length) in enumerate(self.expect.route)
        ]


def _route(scenario: Mapping[str, Any], goal: Any) -> tuple[tuple[str, int], ...]:
    route = scenario.get("route")
    if route is None:
        return ()
    if not isinstance(route, list) or not route:
        raise ScenarioUnreadable(f"the header's route must be a list of legs, got {route!r}")
    legs = []
    for leg in route:
        if not isinstance(leg, Mapping):
            raise ScenarioUnreadable(f"a leg of the header's route is not a table: {leg!r}")
        d, length = leg.get("direction"), leg.get("length")
        if d not in _AXIS_SIGN or not _int(length) or length < 1:
            raise ScenarioUnreadable(f"a leg of the header's route is not valid: {leg!r}")
        legs.append((d, length))
    if goal != sum(length for _, length in legs):
        raise ScenarioUnreadable(
            f"run.goal ({goal!r}) is not the sum of the route's lengths "
            f"({sum(length for _, length in legs)})"
        )
    return tuple(legs)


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
    route = _route(scenario, goal)
    return Expectations(goal=goal, n=n, algorithm=algorithm, monitor_every=every, route=route)
