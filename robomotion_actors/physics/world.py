"""The physical world: which module is in which cell.

The world is plain data.  Only the lattice authority writes it; the invariant
monitors, the trace writer and the metrics read it.  Roles never see it.
"""

from __future__ import annotations

from collections.abc import Iterable

from .lattice import MASK, pack, unpack


class World:
    """Occupancy of the lattice: ``occ`` maps a packed cell to a module id and
    ``pos`` maps a module id to its packed cell."""

    __slots__ = ("occ", "pos", "sum_x", "n")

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
