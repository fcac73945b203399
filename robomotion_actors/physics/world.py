"""The physical world: which module is in which cell.

The world is plain data.  Only the lattice authority writes it; the invariant
monitors, the trace writer and the metrics read it.  Roles never see it.

Occupancy is kept twice: ``occ`` (a dict, the reference every reader may use)
and, for the compiled hot paths, ``grid``: a flat array over a box that holds
every module, one entry a cell (the module id, or -1), so that a sensing
lookup is index arithmetic instead of a hash probe.  The box grows when a
module would leave it.  A world whose box would hold many more cells than
modules (a ring, a long thin line: anything far from solid) keeps no grid and
is read from ``occ`` alone, so the grid never costs more than a few times the
modules' own memory.
"""

from __future__ import annotations

from array import array
from collections.abc import Iterable

from .lattice import BITS, MASK, pack, unpack

try:
    import cython

    COMPILED = cython.compiled
except ImportError:  # pure Python without Cython installed
    COMPILED = False

# Plain module constants (typed in world.pxd: C arithmetic when compiled).
_MASK = MASK
_YSHIFT = BITS
_ZSHIFT = 2 * BITS
# The most cells the grid's box may hold: this many a module, plus a small floor.
GRID_CELLS_PER_MODULE = 16
GRID_FLOOR = 1 << 16


class World:
    """Occupancy of the lattice: ``occ`` maps a packed cell to a module id and
    ``pos`` maps a module id to its packed cell."""

    __slots__ = (
        "occ", "pos", "sum_x", "n", "version", "grid", "_dense", "_gx", "_gy", "_nx", "_ny", "_nz"
    )  # fmt: skip

    def __init__(self, cells: Iterable[tuple[int, int, int]]) -> None:
        self.pos: list[int] = []
        self.occ: dict[int, int] = {}
        sum_x = 0
        for mid, (x, y, z) in enumerate(cells):
            if z < 0:
                raise ValueError(f"module {mid} at {(x, y, z)} is below the ground")
            c = pack(x, y, z)
            if c in self.occ:
                raise ValueError(f"modules {self.occ[c]} and {mid} share cell {(x, y, z)}")
            self.occ[c] = mid
            self.pos.append(c)
            sum_x += x
        self.n = len(self.pos)
        self.sum_x = sum_x
        self.version = 0  # counts the relocations
        self.grid = array("i")
        self._dense = False  # whether ``grid`` is kept (else ``occ`` alone answers)
        self._gx = self._gy = 0
        self._nx = self._ny = self._nz = 0
        self._fit(-1)

    def __reduce__(self):
        # (The grid is rebuilt from ``pos``; ``pos`` and ``occ`` go as they are, so that
        # whoever shares them with the world still does after unpickling.)
        return (_restore, (self.pos, self.occ, self.sum_x, self.n, self.version))

    def position(self, mid: int) -> tuple[int, int, int]:
        """The ``(x, y, z)`` of module ``mid``."""
        return unpack(self.pos[mid])

    def mean_x(self) -> float:
        """The mean ``x`` of all modules (kept incrementally)."""
        return self.sum_x / self.n if self.n else 0.0

    def relocate(self, mid: int, dest: int) -> None:
        """Move module ``mid`` to the empty cell ``dest``.  Authority only."""
        src = self.pos[mid]
        del self.occ[src]
        self.occ[dest] = mid
        self.pos[mid] = dest
        self.sum_x += (dest & MASK) - (src & MASK)
        self.version += 1
        if not self._dense:
            return
        i = self._index(dest)
        if i < 0:
            self._fit(dest)  # (``pos`` already says where everyone is)
        else:
            self.grid[self._index(src)] = -1
            self.grid[i] = mid

    # -- the grid -----------------------------------------------------------------------
    def at(self, c: int) -> int:
        """The id of the module in packed cell ``c``, or -1 if it is empty."""
        if COMPILED and self._dense:
            i = self._index(c)
            return -1 if i < 0 else self.grid[i]
        return self.occ.get(c, -1)

    def __contains__(self, c: int) -> bool:
        """Is packed cell ``c`` occupied?  (So that the world stands in for ``occ``.)"""
        if COMPILED and self._dense:
            i = self._index(c)
            return i >= 0 and self.grid[i] >= 0
        return c in self.occ

    def _index(self, c: int) -> int:
        """The grid entry of packed cell ``c``, or -1 outside the box."""
        x = (c & _MASK) - self._gx
        y = ((c >> _YSHIFT) & _MASK) - self._gy
        z = c >> _ZSHIFT
        if 0 <= x < self._nx and 0 <= y < self._ny and 0 <= z < self._nz:
            return (z * self._ny + y) * self._nx + x
        return -1

    def _fit(self, extra: int) -> None:
        """Make the box hold every module (and cell ``extra`` if not -1), with a
        margin of a quarter of its extent on each side, and fill it from ``pos``."""
        pos = self.pos
        cells = pos if extra < 0 else [*pos, extra]
        if not cells:
            self.grid = array("i")
            self._nx = self._ny = self._nz = 0
            self._dense = False
            return
        xs = [c & MASK for c in cells]
        ys = [(c >> BITS) & MASK for c in cells]
        zs = [c >> _ZSHIFT for c in cells]
        x0, x1 = min(xs), max(xs)
        y0, y1 = min(ys), max(ys)
        z1 = max(zs)
        mx = 2 + (x1 - x0) // 4
        my = 2 + (y1 - y0) // 4
        self._gx = x0 - mx
        self._gy = y0 - my
        self._nx = x1 - x0 + 1 + 2 * mx
        self._ny = y1 - y0 + 1 + 2 * my
        self._nz = z1 + 3 + z1 // 4
        if self._nx * self._ny * self._nz > GRID_CELLS_PER_MODULE * len(cells) + GRID_FLOOR:
            self.grid = array("i")  # far from solid: read from ``occ`` alone, from now on
            self._nx = self._ny = self._nz = 0
            self._dense = False
            return
        self._dense = True
        grid = array("i", [-1]) * (self._nx * self._ny * self._nz)
        for mid in range(len(pos)):
            grid[self._index(pos[mid])] = mid
        self.grid = grid


def _restore(pos: list[int], occ: dict[int, int], sum_x: int, n: int, version: int) -> World:
    """A pickled world back (see ``World.__reduce__``)."""
    world = World(())
    world.pos = pos
    world.occ = occ
    world.sum_x = sum_x
    world.n = n
    world.version = version
    world._fit(-1)
    return world
