"""Front skew: how far a tunnel's L-groups reach beyond those of the tunnel below.

A figure, not an invariant of SPEC 3.  It reads the world's positions and the
role names the runtime reports (``"lmain"``), nothing of the role code, and it
is not told the direction of travel: it reads each tunnel's direction from where
its L-mains stand.  An L-main never moves (it stops being one first), so the
figure changes only when a module takes or leaves the L-main role.

A tunnel is a line of L-mains on one floor (``z // 2``).  Along ``x`` (the start
layout of SPEC 7: the L-main of the tunnel ``(j, k)`` at ``(x, 2j, 2k)``) the
L-mains of one slice stand two cells apart across ``y`` (an L-child-2 between
them); a robot that has turned to travel along ``y`` has its L-mains in rows of
one ``x``, side by side along ``y``.  So an L-main with another L-main beside it
along ``y`` (same ``x`` and ``z``) counts in a tunnel along ``y``, keyed by its
``x`` and floor, its extent in ``y``; one with another L-main beside it along
``x``, or with none beside it along ``y``, counts in a tunnel along ``x``, keyed
by ``y // 2`` and floor, its extent in ``x`` (every L-main of a robot that never
turns: the start layout's figure).  The L-main at a turn's corner, with
neighbours both ways, counts in both.  (Read along ``x`` only, each row of a
turned robot is a tunnel of its own and its lead goes unseen, and two columns of
new sections side by side are compared with each other; read along ``y`` only,
the corner's L-main would shorten the old tunnel's line by a slice.)

The skew of a tunnel over a tunnel below it (in the same vertical stack: the same
key but the floor, not only the next floor down) is how many slices its extent
passes the other's, at either end: ``max(hi - hi_below, lo_below - lo, 0)``; the
front skew is the largest over all such pairs (0 for a stack of one, or a tunnel
with no L-main).  Assembly bottom-up at the front (a new L-group only on a
complete column) and disassembly top-down at the back (paper, Theorem 1) keep it
at most 1 whichever way the robot travels.  ``worst`` is the largest skew seen,
``now`` the skew after the last update.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from ...physics.lattice import unpack

LMAIN = "lmain"
ALONG_X, ALONG_Y = 0, 1  # the direction of a tunnel's line (the first item of its key)


class FrontSkewMonitor:
    """The largest lead of a tunnel over a tunnel below it, kept incrementally."""

    __slots__ = ("_pos", "_cells", "_cell_of", "_lines", "_rows", "_skews", "worst", "now")

    def __init__(self, pos: Sequence[int], names: Sequence[str]) -> None:
        self._pos = pos  # module id -> packed cell (the world's, read only)
        self._cells: dict[tuple[int, int, int], int] = {}  # an L-main's cell -> its id
        self._cell_of: dict[int, tuple[int, int, int]] = {}  # and back (where it became one)
        self._lines: dict[int, tuple[bool, bool]] = {}  # L-main -> (along x, along y)
        # tunnel key (direction, stack, floor) -> {place along the line: L-mains there}
        self._rows: dict[tuple[int, int, int], dict[int, int]] = {}
        self._skews: dict[tuple[int, int], int] = {}  # vertical stack -> its skew
        for mid, name in enumerate(names):
            if name == LMAIN:
                cell = unpack(pos[mid])
                self._cells[cell] = mid
                self._cell_of[mid] = cell
        for mid in list(self._cell_of):
            self._recheck(mid, set())
        for stack in {key[:2] for key in self._rows}:
            self._skews[stack] = self._skew(stack)
        self.now = max(self._skews.values(), default=0)
        self.worst = self.now

    def _count(self, line: tuple[tuple[int, int, int], int], by: int) -> tuple[int, int]:
        """Add ``by`` (1 or -1) L-mains at a place of a tunnel's line; its stack."""
        key, at = line
        row = self._rows.setdefault(key, {})
        left = row.get(at, 0) + by
        if left:
            row[at] = left
        else:
            del row[at]
        return key[:2]

    def _recheck(self, mid: int, touched: set[tuple[int, int]]) -> None:
        """Count L-main ``mid`` in the tunnels its neighbours say (along x, along y, or
        both); the stacks that change go into ``touched``."""
        x, y, z = cell = self._cell_of[mid]
        cells = self._cells
        beside_y = (x, y - 1, z) in cells or (x, y + 1, z) in cells
        beside_x = (x - 1, y, z) in cells or (x + 1, y, z) in cells
        now = (beside_x or not beside_y, beside_y)
        was = self._lines.get(mid, (False, False))
        if now == was:
            return
        self._lines[mid] = now
        if now[0] != was[0]:
            touched.add(self._count(_x_line(cell), 1 if now[0] else -1))
        if now[1] != was[1]:
            touched.add(self._count(_y_line(cell), 1 if now[1] else -1))

    def _skew(self, stack: tuple[int, int]) -> int:
        """The largest lead of a tunnel of this vertical stack over one below it."""
        rows = self._rows
        worst = 0
        lowest_hi = lowest_lo = None  # the least far-reaching ends below, so far
        for floor in sorted(key[2] for key in rows if key[:2] == stack):
            row = rows[(*stack, floor)]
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
        touched: set[tuple[int, int]] = set()
        cells = self._cells
        for mid, name in changes:
            was = mid in self._cell_of
            if was == (name == LMAIN):
                continue
            if was:  # from the cell it became an L-main in (it may have moved since)
                cell = self._cell_of[mid]
                along_x, along_y = self._lines.pop(mid)
                if along_x:
                    touched.add(self._count(_x_line(cell), -1))
                if along_y:
                    touched.add(self._count(_y_line(cell), -1))
                del self._cell_of[mid]
                del cells[cell]
            else:
                cell = unpack(self._pos[mid])
                cells[cell] = mid
                self._cell_of[mid] = cell
            # this L-main and the ones beside it may change the tunnels they count in
            x, y, z = cell
            for c in (cell, (x, y - 1, z), (x, y + 1, z), (x - 1, y, z), (x + 1, y, z)):
                other = cells.get(c)
                if other is not None:
                    self._recheck(other, touched)
        if touched:
            skews = self._skews
            for stack in touched:
                skews[stack] = self._skew(stack)
            self.now = max(skews.values(), default=0)
            if self.now > self.worst:
                self.worst = self.now
        return self.now


def _x_line(cell: tuple[int, int, int]) -> tuple[tuple[int, int, int], int]:
    """The tunnel along x an L-main at ``cell`` counts in, and its place on it."""
    x, y, z = cell
    return (ALONG_X, y // 2, z // 2), x


def _y_line(cell: tuple[int, int, int]) -> tuple[tuple[int, int, int], int]:
    """The tunnel along y an L-main at ``cell`` with a neighbour along y counts in."""
    x, y, z = cell
    return (ALONG_Y, x, z // 2), y
