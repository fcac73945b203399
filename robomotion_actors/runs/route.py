"""Distance along a route: the goal of a steered run (SPEC 7, generalised).

A route is a list of legs, each a direction in the ground plane (``+x``, ``-x``,
``+y``, ``-y``) and a length in units.  Without a route, the goal is the one leg
``+x`` of ``D`` units, and everything below reduces to SPEC 7's definitions.

With ``c(t)`` the centre of mass of the modules at step ``t`` (their mean ``x``
and ``y``):

* leg 1 starts at step 0, at the point ``c(0)``;
* the progress on leg ``k`` at step ``t`` is ``u_k . (c(t) - o_k)``: how far the
  centre of mass has come along the leg's direction ``u_k`` from the leg's start
  point ``o_k`` (negative while it still moves the other way);
* leg ``k`` is done at the first step at which its progress is at least its
  length; the next leg starts there, at that step's ``c(t)`` (what the robot went
  past the end of a leg, or sideways, counts for nothing);
* the **distance travelled along the route** is the lengths of the legs done plus
  the progress on the current one (once all are done: the lengths of all legs but
  the last, plus the progress on the last); the goal is the sum of the lengths, and the
  run ends at the first step at which the last leg is done.

Everything is kept as sums of coordinates (``n`` times the centre of mass), so
"done" is decided in integers, exactly.  ``checks/goal.py`` recomputes the same
from a trace with code of its own.
"""

from __future__ import annotations

from collections.abc import Sequence

DIRECTIONS = {"+x": (0, 1), "-x": (0, -1), "+y": (1, 1), "-y": (1, -1)}
"""A leg's direction: (axis: 0 for x, 1 for y; sign)."""


class Route:
    """The legs of a route and how far along them the robot is (picklable: a
    checkpoint keeps it)."""

    __slots__ = ("legs", "n", "leg", "origin", "sums", "done_at")

    def __init__(self, legs: Sequence[tuple[str, int]], n: int, start: tuple[int, int]) -> None:
        if not legs:
            raise ValueError("a route needs at least one leg")
        for direction, length in legs:
            if direction not in DIRECTIONS:
                raise ValueError(
                    f"a leg goes along one of {', '.join(DIRECTIONS)}, not {direction!r}"
                )
            if length < 1:
                raise ValueError(f"a leg is at least 1 unit long, got {length}")
        self.legs = [(d, int(length)) for d, length in legs]
        self.n = n
        self.leg = 0  # the current leg (len(legs): all done)
        self.origin = start  # the sums (x, y) at the start of the current leg
        self.sums = start  # the sums at the latest step seen
        self.done_at: list[int] = []  # the step at which each leg was done

    @property
    def needs_y(self) -> bool:
        """Does any leg run along ``y`` (so the sum of the ``y`` must be kept)?"""
        return any(DIRECTIONS[d][0] == 1 for d, _ in self.legs)

    @property
    def total(self) -> int:
        """The goal: the sum of the legs' lengths."""
        return sum(length for _, length in self.legs)

    @property
    def reached(self) -> bool:
        return self.leg == len(self.legs)

    def _progress(self) -> int:
        """``n`` times the progress on the current leg (once all are done: on the last)."""
        axis, sign = DIRECTIONS[self.legs[min(self.leg, len(self.legs) - 1)][0]]
        return sign * (self.sums[axis] - self.origin[axis])

    def update(self, t: int, sum_x: int, sum_y: int) -> bool:
        """Take the sums at the end of step ``t``; whether the route is done now."""
        self.sums = (sum_x, sum_y)
        if self.leg < len(self.legs) and self._progress() >= self.legs[self.leg][1] * self.n:
            self.done_at.append(t)
            self.leg += 1
            if self.leg < len(self.legs):
                self.origin = self.sums
        return self.reached

    @property
    def distance(self) -> float:
        """The distance travelled along the route (units): the legs done before the
        current one (the last, once all are done) plus the progress on it."""
        current = min(self.leg, len(self.legs) - 1)
        done = sum(length for _, length in self.legs[:current])
        return done + self._progress() / self.n

    def record(self) -> list[dict]:
        """The legs as the metrics report them: direction, length, the step each was done."""
        return [
            {"direction": d, "length": length, "done_at": self.done_at[i] if i < self.leg else None}
            for i, (d, length) in enumerate(self.legs)
        ]
