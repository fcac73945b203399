"""Invariant monitors: connectivity, stability and conservation (SPEC 3).

The monitors read only the world's occupancy (``packed cell -> module id``)
and share no code with the movement rules of the authority or with any role.
Each one is incremental: after building its state once, a ``check`` costs time
proportional to the cells that changed since the previous check, not to the
size of the robot.

    monitor = InvariantMonitor(world.occ, world.n)
    monitor.initial_check()
    ...                                   # moves happen, changed cells are collected
    monitor.check(step, changed_cells)    # -> list[Violation], also kept in .violations

Every checker also has a plain, non-incremental reference implementation
(``is_connected``, ``is_stable``, ``unstable_modules``) used by the tests to
cross-check the incremental ones.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import NamedTuple


class Violation(NamedTuple):
    """One invariant failing at the end of one time step."""

    step: int
    kind: str  # "connectivity", "stability" or "conservation"
    modules: tuple[int, ...]
    detail: str


# The checkers import Violation from this package, so it must exist first.
from .connectivity import ConnectivityMonitor, components, is_connected  # noqa: E402
from .conservation import ConservationMonitor  # noqa: E402
from .skew import FrontSkewMonitor  # noqa: E402
from .stability import StabilityMonitor, is_stable, unstable_modules  # noqa: E402


class InvariantMonitor:
    """All three invariants of SPEC 3 over one live occupancy mapping."""

    __slots__ = ("conservation", "connectivity", "stability", "violations", "checks")

    def __init__(self, occ: Mapping[int, int], n: int) -> None:
        self.conservation = ConservationMonitor(occ, n)
        self.connectivity = ConnectivityMonitor(occ, n)
        self.stability = StabilityMonitor(occ, n)
        self.violations: list[Violation] = []
        self.checks = 0

    def initial_check(self, step: int = 0) -> list[Violation]:
        """The violations of the configuration the monitor was built on."""
        found = (
            self.conservation.initial_check(step)
            + self.connectivity.initial_check(step)
            + self.stability.initial_check(step)
        )
        self.violations.extend(found)
        self.checks += 1
        return found

    def check(self, step: int, changed: Iterable[int]) -> list[Violation]:
        """The violations now, given every cell whose occupancy changed since the last check."""
        cells = changed if isinstance(changed, set | frozenset) else set(changed)
        found = (
            self.conservation.check(step, cells)
            + self.connectivity.check(step, cells)
            + self.stability.check(step, cells)
        )
        self.violations.extend(found)
        self.checks += 1
        return found


__all__ = [
    "ConnectivityMonitor",
    "ConservationMonitor",
    "FrontSkewMonitor",
    "InvariantMonitor",
    "StabilityMonitor",
    "Violation",
    "components",
    "is_connected",
    "is_stable",
    "unstable_modules",
]
