"""Front skew: how far a tunnel's L-groups reach beyond those of the tunnel below.

A figure, not an invariant of SPEC 3.  It reads the world's positions and the
role names the runtime reports (``"lmain"``), nothing of the role code, and it
does not know the direction of travel.  A tunnel is the line of L-mains of the
start layout of SPEC 7: the L-main of the tunnel ``(j, k)`` stands at
``(x, 2j, 2k)``; its extent is the smallest and the largest ``x`` of its
L-mains.  An L-main never moves (it stops being one first), so the extents
change only when a module takes or leaves the L-main role.

The skew of a tunnel over a tunnel below it (in the same vertical stack, not
only the next one down) is how many slices its extent passes the other's, at
either end: ``max(hi - hi_below, lo_below - lo, 0)``; the front skew is the
largest over all such pairs (0 for a stack of one, or a tunnel with no L-main).
Assembly bottom-up at the front (a new L-group only on a complete column) and
disassembly top-down at the back (paper, Theorem 1) keep it at most 1 whichever
way the robot travels.  ``worst`` is the largest skew seen, ``now`` the skew
after the last update.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from ...physics.lattice import unpack

LMAIN = "lmain"


class FrontSkewMonitor:
    """The largest lead of a tunnel over a tunnel below it, kept incrementally."""

    __slots__ = ("_pos", "_where", "_rows", "_skews", "worst", "now")

    def __init__(self, pos: Sequence[int], names: Sequence[str]) -> None:
        self._pos = pos  # module id -> packed cell (the world's, read only)
        self._where: dict[int, tuple[tuple[int, int], int]] = {}  # L-main -> (tunnel, x)
        self._rows: dict[tuple[int, int], dict[int, int]] = {}  # tunnel -> {x: L-mains}
        self._skews: dict[int, int] = {}  # vertical stack -> its skew
        for mid, name in enumerate(names):
            if name == LMAIN:
                self._add(mid)
        for column in {key[0] for key in self._rows}:
            self._skews[column] = self._skew(column)
        self.now = max(self._skews.values(), default=0)
        self.worst = self.now

    def _add(self, mid: int) -> tuple[int, int]:
        x, y, z = unpack(self._pos[mid])
        key = (y // 2, z // 2)
        row = self._rows.setdefault(key, {})
        row[x] = row.get(x, 0) + 1
        self._where[mid] = (key, x)
        return key

    def _remove(self, mid: int) -> tuple[int, int] | None:
        place = self._where.pop(mid, None)
        if place is None:
            return None
        key, x = place
        row = self._rows[key]
        left = row[x] - 1
        if left:
            row[x] = left
        else:
            del row[x]
        return key

    def _skew(self, column: int) -> int:
        """The largest lead of a tunnel of this vertical stack over one below it."""
        rows = self._rows
        worst = 0
        lowest_hi = lowest_lo = None  # the least far-reaching ends below, so far
        for k in sorted(key[1] for key in rows if key[0] == column):
            row = rows[(column, k)]
            if not row:
                continue
            hi, lo = max(row), min(row)
            if lowest_hi is not None:
                worst = max(worst, hi - lowest_hi, lowest_lo - lo)
                lowest_hi, lowest_lo = min(lowest_hi, hi), max(lowest_lo, lo)
            else:
                lowest_hi, lowest_lo = hi, lo
        return worst

    def update(self, changes: Iterable[tuple[int, str]]) -> int:
        """Take role changes ``(module, role name)`` in order; the skew now."""
        touched: set[int] = set()
        for mid, name in changes:
            key = self._remove(mid)
            if key is not None:
                touched.add(key[0])
            if name == LMAIN:
                touched.add(self._add(mid)[0])
        if touched:
            skews = self._skews
            for column in touched:
                skews[column] = self._skew(column)
            self.now = max(skews.values(), default=0)
            if self.now > self.worst:
                self.worst = self.now
        return self.now
