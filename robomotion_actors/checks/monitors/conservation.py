"""Conservation (SPEC 3): no module appears, disappears or is duplicated.

The monitor keeps its own mirror of the occupancy (cell -> id and id -> cell),
updated only from the cells reported as changed, and checks each update
against the live mapping: the count is still ``n``, every id in a changed cell
is a known id seen in one cell only, a module that left a changed cell is
found in another changed cell, and a module that arrived in a changed cell left
a cell that was also reported.  If the checks pass and the caller reported every
change, the live mapping is again a bijection onto the ids ``0 .. n-1``.  After a
violation the mirror is rebuilt from the live mapping, so one fault is reported
once.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping

from ...physics.lattice import unpack
from . import Violation


class ConservationMonitor:
    """Incremental check that the modules are exactly the ids ``0 .. n-1``, each in one cell."""

    __slots__ = ("occ", "n", "at", "where", "violations", "checks")

    def __init__(self, occ: Mapping[int, int], n: int) -> None:
        self.occ = occ
        self.n = n
        self.at: dict[int, int] = {}
        self.where: dict[int, int] = {}
        self._resync()
        self.violations: list[Violation] = []
        self.checks = 0

    def _resync(self) -> None:
        self.at = dict(self.occ)
        self.where = {mid: cell for cell, mid in self.at.items()}

    def initial_check(self, step: int = 0) -> list[Violation]:
        """The violations of the configuration the monitor was built on."""
        self.checks += 1
        problems: list[tuple[tuple[int, ...], str]] = []
        ids = list(self.occ.values())
        if len(self.occ) != self.n:
            problems.append(((), f"{len(self.occ)} modules, expected {self.n}"))
        twice = sorted(m for m, k in Counter(ids).items() if k > 1)
        if twice:
            problems.append((tuple(twice), "modules in more than one cell"))
        missing = sorted(set(range(self.n)) - set(ids))
        if missing:
            problems.append((tuple(missing), "modules missing"))
        strange = sorted(m for m in set(ids) if not (isinstance(m, int) and 0 <= m < self.n))
        if strange:
            problems.append((tuple(strange), f"ids outside 0..{self.n - 1}"))
        return self._report(step, problems)

    def check(self, step: int, changed: Iterable[int]) -> list[Violation]:
        """Check the changed cells against the mirror, then update the mirror."""
        self.checks += 1
        occ, at, where = self.occ, self.at, self.where
        zone = changed if isinstance(changed, set | frozenset) else set(changed)
        problems, now = self._compare(zone, zone)
        if problems:
            # (Listed in the order of the cells, whatever the order of the set.)
            problems, now = self._compare(sorted(zone), zone)
        if problems:
            self._resync()
        else:
            for cell in zone:
                mid = occ.get(cell)
                if mid is None:
                    at.pop(cell, None)
                else:
                    at[cell] = mid
            where.update(now)
        return self._report(step, problems)

    def _compare(
        self, cells: Iterable[int], zone: set[int] | frozenset[int]
    ) -> tuple[list[tuple[tuple[int, ...], str]], dict[int, int]]:
        """The problems found in the changed ``cells`` (``zone``, in some order),
        and who is in them now."""
        occ, at, where = self.occ, self.at, self.where
        problems: list[tuple[tuple[int, ...], str]] = []
        if len(occ) != self.n:
            problems.append(((), f"{len(occ)} modules, expected {self.n}"))
        now: dict[int, int] = {}
        for cell in cells:
            mid = occ.get(cell)
            if mid is None:
                continue
            if mid in now:
                problems.append(
                    ((mid,), f"module {mid} in two cells {unpack(now[mid])} and {unpack(cell)}")
                )
            now[mid] = cell
            old = where.get(mid)
            if old is None:
                problems.append(((mid,), f"unknown module {mid} appeared at {unpack(cell)}"))
            elif old != cell and old not in zone:
                if occ.get(old) == mid:
                    problems.append(
                        (
                            (mid,),
                            f"module {mid} duplicated: still at {unpack(old)}, "
                            f"also at {unpack(cell)}",
                        )
                    )
                else:
                    problems.append(
                        (
                            (mid,),
                            f"module {mid} left {unpack(old)} "
                            f"but that cell was not reported as changed",
                        )
                    )
        for cell in cells:
            before = at.get(cell)
            if before is not None and before not in now and occ.get(cell) != before:
                problems.append(
                    (
                        (before,),
                        f"module {before} left {unpack(cell)} and was not seen in any changed cell",
                    )
                )
        return problems, now

    def _report(self, step: int, problems: list[tuple[tuple[int, ...], str]]) -> list[Violation]:
        if not problems:
            return []
        modules = tuple(sorted({m for mods, _ in problems for m in mods}))
        detail = "; ".join(text for _, text in problems[:5])
        if len(problems) > 5:
            detail += f"; and {len(problems) - 5} more"
        found = [Violation(step, "conservation", modules, detail)]
        self.violations.extend(found)
        return found
