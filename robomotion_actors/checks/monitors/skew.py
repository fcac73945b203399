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
along ``y`` (same ``x`` and ``z``) belongs to a tunnel along ``y``, keyed by its
``x`` and floor, its extent the smallest and largest ``y``; every other one to a
tunnel along ``x``, keyed by ``y // 2`` and floor, its extent in ``x``.  (A robot
that never turns has no L-main of the first kind: the figure is the start
layout's.)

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

    __slots__ = ("_pos", "_cells", "_cell_of", "_where", "_rows", "_skews", "worst", "now")

    def __init__(self, pos: Sequence[int], names: Sequence[str]) -> None:
        self._pos = pos  # module id -> packed cell (the world's, read only)
        self._cells: dict[tuple[int, int, int], int] = {}  # an L-main's cell -> its id
        self._cell_of: dict[int, tuple[int, int, int]] = {}  # and back (where it became one)
        # L-main -> (tunnel key (direction, stack, floor), its place along the line)
        self._where: dict[int, tuple[tuple[int, int, int], int]] = {}
        self._rows: dict[tuple[int, int, int], dict[int, int]] = {}  # tunnel -> {place: L-mains}
        self._skews: dict[tuple[int, int], int] = {}  # vertical stack -> its skew
        for mid, name in enumerate(names):
            if name == LMAIN:
                self._cells[unpack(pos[mid])] = mid
                self._cell_of[mid] = unpack(pos[mid])
        for mid in self._cells.values():
            self._place(mid)
        for stack in {key[:2] for key in self._rows}:
            self._skews[stack] = self._skew(stack)
        self.now = max(self._skews.values(), default=0)
        self.worst = self.now

    def _key(self, cell: tuple[int, int, int]) -> tuple[tuple[int, int, int], int]:
        x, y, z = cell
        cells = self._cells
        if (x, y - 1, z) in cells or (x, y + 1, z) in cells:
            return (ALONG_Y, x, z // 2), y
        return (ALONG_X, y // 2, z // 2), x

    def _place(self, mid: int) -> tuple[int, int] | None:
        """Put L-main ``mid`` in the tunnel its cell says (moving it if it was in another);
        the stacks it left and joined, or ``None`` if nothing changed."""
        key, at = self._key(self._cell_of[mid])
        old = self._where.get(mid)
        if old == (key, at):
            return None
        left = self._unplace(mid)
        row = self._rows.setdefault(key, {})
        row[at] = row.get(at, 0) + 1
        self._where[mid] = (key, at)
        return left, key[:2]  # type: ignore[return-value]

    def _unplace(self, mid: int) -> tuple[int, int] | None:
        place = self._where.pop(mid, None)
        if place is None:
            return None
        key, at = place
        row = self._rows[key]
        left = row[at] - 1
        if left:
            row[at] = left
        else:
            del row[at]
        return key[:2]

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
            was = mid in self._where
            if was == (name == LMAIN):
                continue
            if was:  # from the cell it became an L-main in (it may have moved since)
                cell = self._cell_of.pop(mid)
                del cells[cell]
                stack = self._unplace(mid)
                if stack is not None:
                    touched.add(stack)
            else:
                cell = unpack(self._pos[mid])
                cells[cell] = mid
                self._cell_of[mid] = cell
            # this L-main and the ones beside it along y may change direction
            x, y, z = cell
            for c in ((x, y - 1, z), cell, (x, y + 1, z)):
                other = cells.get(c)
                if other is not None:
                    moved = self._place(other)
                    if moved is not None:
                        touched.update(s for s in moved if s is not None)
        if touched:
            skews = self._skews
            for stack in touched:
                skews[stack] = self._skew(stack)
            self.now = max(skews.values(), default=0)
            if self.now > self.worst:
                self.worst = self.now
        return self.now
